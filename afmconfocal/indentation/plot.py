"""Figures of indentation fits and modulus maps (matplotlib, imported only when called).

Axes in display units (µm, nN, kPa); the data stay in SI.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from afmconfocal.indentation.fit import IndentationFit, IndentationOptions, _baselines
from afmconfocal.indentation.models import shape_function
from afmconfocal.util.figures import _pyplot, save_figure

if TYPE_CHECKING:  # the record drawn; maps.write_map imports this module to draw it
    from afmconfocal.indentation.maps import ModulusMap

__all__ = ["plot_modulus_map", "plot_indentation_fit"]


def plot_modulus_map(mm: ModulusMap, path: str | Path, *, title: str = "") -> Path:
    """Modulus map (colour bar in kPa) beside the contact-point height map (µm)."""
    plt = _pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.0, 3.8))
    ext = [v * 1e6 for v in mm.extent_m]
    im1 = a1.imshow(mm.E_Pa / 1e3, origin="lower", extent=ext, cmap="viridis",
                    interpolation="nearest")
    from matplotlib.ticker import ScalarFormatter

    cb = fig.colorbar(im1, ax=a1, label="E (kPa)")
    cb.formatter = ScalarFormatter(useOffset=False)
    cb.update_ticks()
    a1.set_title(f"Young's modulus ({mm.model}); median {mm.median_E_Pa() / 1e3:.3g} kPa",
                 fontsize=8)
    cp = mm.contact_point_m
    rel = (cp - np.nanmin(cp)) * 1e6 if np.isfinite(cp).any() else cp
    im2 = a2.imshow(rel, origin="lower", extent=ext, cmap="magma", interpolation="nearest")
    fig.colorbar(im2, ax=a2, label="contact point − min (µm)")
    a2.set_title("contact-point height", fontsize=8)
    for ax in (a1, a2):
        ax.set_xlabel("x (µm)")
        ax.set_ylabel("y (µm)")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.subplots_adjust(left=0.08, right=0.95, bottom=0.14, top=0.86, wspace=0.35)
    return save_figure(fig, path)


def plot_indentation_fit(height_m: np.ndarray, force_N: np.ndarray, spring_constant: float,
                         fit: IndentationFit, options: IndentationOptions, path: str | Path,
                         *, title: str = "") -> Path:
    """Approach force (baseline removed) against tip position with the fitted model and the
    contact point."""
    plt = _pyplot()
    h = np.asarray(height_m, dtype=float)
    f = np.asarray(force_N, dtype=float)
    ok = np.isfinite(h) & np.isfinite(f)
    h, f = h[ok], f[ok]
    if options.baseline != "none" and h.size:  # the fit's baseline line, as it was removed
        s, o, r, *_ = _baselines(h[None], f[None], np.ones((1, h.size), bool),
                                 options.threshold_sigma)
        f = f - o[0] - s[0] * (h - r[0])
    z = h + f / spring_constant
    fig, ax = plt.subplots(figsize=(5.6, 3.8))
    ax.plot(z * 1e6, f * 1e9, ".", ms=2, color="0.4", label="approach")
    if fit.ok:
        zz = np.linspace(np.nanmin(z), np.nanmax(z), 400)
        G, _ = shape_function(fit.contact_point_m - zz, options.geometry(), fit.poisson_ratio)
        model = fit.offset_N + fit.E_Pa / (1 - fit.poisson_ratio**2) * G
        sel = model <= np.nanmax(f) * 1.2
        ax.plot(zz[sel] * 1e6, model[sel] * 1e9, "-", color="C3",
                label=f"{fit.model}: E = {fit.E_Pa / 1e3:.3g} ± {fit.E_err_Pa / 1e3:.2g} kPa")
        ax.axvline(fit.contact_point_m * 1e6, color="C0", ls="--", lw=0.8,
                   label="contact point")
    ax.set_xlabel("tip position (µm)")
    ax.set_ylabel("force (nN)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.14, top=0.9)
    return save_figure(fig, path)
