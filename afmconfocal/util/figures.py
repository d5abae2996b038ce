"""The figure helpers every plot shares: a headless pyplot and an atomic PNG save.

Matplotlib is imported only when called; numerical modules never import this one. Axes
are labelled with units (µm, nN, V) for reading; the data stay in SI.
"""

from __future__ import annotations

from pathlib import Path

from afmconfocal.util.atomic import atomic_path

__all__ = ["save_figure"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, dpi: int = 110) -> Path:
    """Save ``fig`` as PNG atomically and close it."""
    plt = _pyplot()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    plt.close(fig)
    return Path(path)
