"""Figures of lateral tests and friction-loop calibrations (matplotlib, imported only when called).

Axes are labelled with units (µm, nN, mV) for reading; the data stay in SI.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from afmconfocal.util.figures import _pyplot, save_figure

__all__ = ["plot_lateral", "plot_calibration"]


def plot_lateral(result, path: str | Path, *, title: str = "") -> Path:
    """F_L against stage displacement with F_peak, drops and plateau marked."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    ax.plot(result.x_m * 1e6, result.force_N * 1e9, lw=0.8, color="0.3", label="F_L")
    ax.plot(result.x_peak_m * 1e6, result.F_peak_N * 1e9, "o", color="C3",
            label=f"F_peak = {result.F_peak_N * 1e9:.3g} nN")
    for d in result.precipitous_drops:
        ax.annotate("", xy=(d.x_end_m * 1e6, d.force_after_N * 1e9),
                    xytext=(d.x_start_m * 1e6, d.force_before_N * 1e9),
                    arrowprops={"arrowstyle": "->", "color": "C0"})
    if np.isfinite(result.plateau_N):
        ax.axhline(result.plateau_N * 1e9, color="C2", ls="--", lw=0.8,
                   label=f"plateau = {result.plateau_N * 1e9:.3g} nN")
    ax.set_xlabel("lateral displacement x (µm)")
    ax.set_ylabel("lateral force F_L (nN)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.14, top=0.9)
    return save_figure(fig, path)


def plot_calibration(cal, path: str | Path, *, title: str = "") -> Path:
    """Loop half-width against load with the fitted line and α."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 3.6))
    L = np.asarray(cal.loads_N)
    W = np.asarray(cal.halfwidths_V)
    ax.plot(L * 1e9, W * 1e3, "o", label="friction loops")
    xx = np.linspace(min(0.0, L.min()), L.max(), 50)
    ax.plot(xx * 1e9, (cal.slope_V_per_N * xx + cal.intercept_V) * 1e3, "-",
            label=f"α = {cal.alpha_N_per_V * 1e9:.4g} nN/V (μ = {cal.mu_ref:g})")
    ax.set_xlabel("normal load L (nN)")
    ax.set_ylabel("loop half-width W (mV)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.14, top=0.9)
    return save_figure(fig, path)
