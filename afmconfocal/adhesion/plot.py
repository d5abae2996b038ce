"""Figure of a normal approach/retract curve with its pull-off.

Matplotlib is imported only when called.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from afmconfocal.io.errors import LoaderError
from afmconfocal.util.figures import _pyplot, save_figure

__all__ = ["plot_adhesion_curve"]


def plot_adhesion_curve(curve, path: str | Path, *, title: str = "",
                        pull_off_N: float | None = None) -> Path:
    """Force against piezo height for every segment, the pull-off marked."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.6, 3.8))
    lowest = None
    for seg in curve.segments:
        if "vDeflection" not in seg.channel_names or "height" not in seg.channel_names:
            continue
        try:
            f = seg.channels["vDeflection"]
        except LoaderError:  # uncalibrated or damaged: plot nothing for it
            continue
        h = seg.channels["height"]
        ax.plot(h * 1e6, f * 1e9, lw=0.8, label=seg.kind)
        if seg.kind == "retract" and len(f):
            j = int(np.argmin(f))
            lowest = (h[j], f[j])
    if pull_off_N is not None and np.isfinite(pull_off_N) and lowest is not None:
        # the raw minimum of the retract; the label gives the baseline-corrected pull-off
        ax.plot(lowest[0] * 1e6, lowest[1] * 1e9, "v", color="C3",
                label=f"pull-off {pull_off_N * 1e9:.3g} nN (baseline-corrected)")
    ax.set_xlabel("piezo height (µm)")
    ax.set_ylabel("force (nN)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.14, top=0.9)
    return save_figure(fig, path)
