"""Figure of a Prony fit: data, fit, uncertainty band and residuals (matplotlib, lazy)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afmconfocal.rheology.diagnostics import band
from afmconfocal.rheology.prony import PronySeries

__all__ = ["plot_prony"]


def plot_prony(
    series: PronySeries,
    cov_log: NDArray[np.float64],
    data: dict[str, Any] | None,
    path: str | Path,
    *,
    title: str = "",
) -> Path:
    """Save a three-panel figure: G', G'' (data, fit, 95 % band), residuals, and G(t).

    Parameters
    ----------
    series : PronySeries
        The fitted series.
    cov_log : ndarray
        Covariance of the log-parameters (``PronyFit.cov_log``; empty for no band).
    data : dict, optional
        ``{"omega_rad_s", "G_storage_Pa", "G_loss_Pa"}`` or ``{"t_s", "G_Pa"}`` (SI), as
        in the ``data`` key of the fit JSON.
    path : str or Path
        Output image (format from the suffix).
    title : str
        Figure title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), height_ratios=[3, 1.3],
                             layout="constrained")
    ax_w, ax_t = axes[0]
    ax_r, ax_rt = axes[1]
    freq = data is not None and "omega_rad_s" in data
    if freq:
        w = np.asarray(data["omega_rad_s"], float)
        lo, hi = np.log10(w.min()) - 0.5, np.log10(w.max()) + 0.5
    else:
        tau = series.tau_s if series.n_modes else np.array([1.0])
        lo, hi = np.log10(1 / tau.max()) - 1, np.log10(1 / tau.min()) + 1
    wf = np.logspace(lo, hi, 300)
    for q, colour, label in (("storage", "C0", "G'"), ("loss", "C1", "G''")):
        v, b0, b1 = band(series, cov_log, q, wf)
        ax_w.fill_between(wf, b0, b1, color=colour, alpha=0.2, lw=0)
        ax_w.plot(wf, v, color=colour, label=f"{label} fit")
    if freq:
        gp, gpp = np.asarray(data["G_storage_Pa"], float), np.asarray(data["G_loss_Pa"], float)
        ok = gpp > 0
        ax_w.plot(w, gp, "o", color="C0", mfc="none", label="G' data")
        ax_w.plot(w[ok], gpp[ok], "s", color="C1", mfc="none", label="G'' data")
        ax_r.axhline(0, color="k", lw=0.5)
        ax_r.plot(w, 100 * (series.storage(w) / gp - 1), "o", color="C0", mfc="none")
        ax_r.plot(w[ok], 100 * (series.loss(w[ok]) / gpp[ok] - 1), "s", color="C1", mfc="none")
        ax_r.axvspan(wf[0], w.min(), color="0.9")
        ax_r.axvspan(w.max(), wf[-1], color="0.9")
    ax_w.set(xscale="log", yscale="log", ylabel="modulus (Pa)", title="G'(ω), G''(ω), 95 % band")
    ax_w.legend(fontsize=8)
    ax_r.set(xscale="log", xlabel="ω (rad/s)" if freq or data is None else "t (s) (G(t) data)",
             ylabel="residual (%)")
    tf = 1.0 / wf[::-1]
    v, b0, b1 = band(series, cov_log, "relaxation", tf)
    ax_t.fill_between(tf, b0, b1, color="C2", alpha=0.2, lw=0, label="95 % band")
    ax_t.plot(tf, v, color="C2", label="G(t) fit")
    if data is not None and "t_s" in data:
        t, g = np.asarray(data["t_s"], float), np.asarray(data["G_Pa"], float)
        ax_t.plot(t, g, "o", color="C2", mfc="none", label="G(t) data")
        ax_r.axhline(0, color="k", lw=0.5)
        ax_r.plot(t, 100 * (series.relaxation(t) / g - 1), "o", color="C2", mfc="none")
    ax_t.axhline(series.G_inf_Pa, color="0.5", ls="--", lw=0.8, label="G∞")
    ax_t.set(xscale="log", yscale="log", ylabel="G(t) (Pa)", title="relaxation modulus")
    ax_t.legend(fontsize=8)
    with np.errstate(divide="ignore"):
        rel = np.where(v > 0, (b1 - b0) / (2 * v), 0.0)
    ax_rt.plot(tf, 100 * rel, color="C2")
    ax_rt.set(xscale="log", xlabel="t (s)", ylabel="band half-width (%)")
    if title:
        fig.suptitle(title, fontsize=10)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
