"""Figures of a fit: the misfit map with the evaluated interfaces, and measured against
best-fit F_L(x). matplotlib is imported only here."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from afmconfocal.fit.result import FitResult
from afmconfocal.fit.simulator import outcome, scenes_for
from afmconfocal.simulate.store import SceneStore
from afmconfocal.util.figures import _pyplot, save_figure

__all__ = ["plot_misfit_map", "plot_best_fit"]


def plot_misfit_map(res: FitResult, path: str | Path, *, truth: tuple[float, float] | None
                    = None) -> Path:
    """log10 of the surrogate misfit over (σ_max, δ_f), the confidence region's edge, lines
    of equal W_ad, the evaluated interfaces (squares: the start, dots: the sequential
    design) and the best one (star); ``truth`` (σ_max Pa, δ_f m) as a cross."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.2, 4.6))
    S, D = np.meshgrid(res.sigma_axis / 1e3, res.delta_axis * 1e6)
    Z = np.log10(np.maximum(res.grid, 1e-3))
    m = ax.pcolormesh(S, D, Z, shading="auto", cmap="viridis_r")
    fig.colorbar(m, ax=ax, label="log10 misfit (surrogate)")
    ax.contour(S, D, res.grid, levels=[res.threshold], colors="w", linewidths=1.6)
    W = 0.5 * S * 1e3 * D * 1e-6
    po = res.measurements.pull_off
    levels = np.unique(np.round(np.geomspace(W.min(), W.max(), 6), 6))
    cs = ax.contour(S, D, W * 1e3, levels=levels * 1e3, colors="0.85", linewidths=0.6,
                    linestyles="--")
    ax.clabel(cs, fmt="%.2g mJ/m²", fontsize=6)
    if po is not None:
        ax.contour(S, D, W, levels=[po.W_ad_J_m2], colors="orange", linewidths=1.0,
                   linestyles=":" if not po.reached else "-")
    ev = res.evaluations
    for phase, mk in (("initial", "s"), ("sequential", "o")):
        e = [x for x in ev if x.phase == phase]
        if e:
            ax.scatter([x.sigma_max_Pa / 1e3 for x in e], [x.delta_f_m * 1e6 for x in e],
                       marker=mk, s=22, facecolors="none" if phase == "initial" else "k",
                       edgecolors="k", label=f"{phase} ({len(e)})")
    b = res.best
    ax.scatter([b.sigma_max_Pa / 1e3], [b.delta_f_m * 1e6], marker="*", s=180, c="r",
               edgecolors="k", label="best", zorder=5)
    if truth is not None:
        ax.scatter([truth[0] / 1e3], [truth[1] * 1e6], marker="x", s=80, c="m",
                   label="truth", zorder=6)
    from matplotlib.ticker import FormatStrFormatter

    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):  # plain numbers on the log axes
        axis.set_major_formatter(FormatStrFormatter("%g"))
        axis.set_minor_formatter(FormatStrFormatter("%g"))
    ax.tick_params(which="minor", labelsize=6)
    ax.set_xlabel("σ_max (kPa)")
    ax.set_ylabel("δ_f (µm)")
    ax.set_title(f"misfit; white: {100 * res.config.confidence:.0f} % region"
                 + ("; orange: pull-off W_ad" if po is not None else ""), fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_best_fit(res: FitResult, store: str | Path, path: str | Path) -> Path:
    """Measured F_L(x) (binned, to the peak) against the best interface's simulation."""
    plt = _pyplot()
    tests = res.measurements.lateral
    fig, axes = plt.subplots(1, len(tests), figsize=(4.2 * len(tests), 3.4), squeeze=False)
    b = res.best
    st = SceneStore(store)
    scenes = scenes_for(res.measurements, b.sigma_max_Pa, b.delta_f_m, res.config)
    for ax, m, sc in zip(axes[0], tests, scenes, strict=True):
        ax.errorbar(np.asarray(m.x_m) * 1e6, np.asarray(m.force_N) * 1e9,
                    yerr=np.asarray(m.sigma_N) * 1e9, fmt=".", ms=3, color="0.3",
                    label="measured")
        o = outcome(st, sc)
        if o.ok:
            ax.plot(o.x_m * 1e6, o.force_N * 1e9, "r-", lw=1.4,
                    label=f"best fit ({b.sigma_max_Pa / 1e3:.3g} kPa, "
                          f"{b.delta_f_m * 1e6:.3g} µm)")
            ax.plot([o.x_peak_m * 1e6], [o.F_peak_N * 1e9], "r^")
        ax.plot([m.x_peak_m * 1e6], [m.F_peak_N * 1e9], "kv")
        ax.set_xlim(0, 1.3 * max(m.x_peak_m, o.x_peak_m if o.ok else 0) * 1e6)
        fold = {None: "no stack", True: "measured: fold", False: "measured: no fold"}[m.fold]
        ax.set_title(f"{m.name} (d/R {m.d_over_R:.2f}, {fold})", fontsize=8)
        ax.set_xlabel("x (µm)")
        ax.set_ylabel("F_L (nN)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)
