"""Figures of a run in the style of the paper's Fig. 3 (matplotlib imported lazily)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_run", "read_history"]


def read_history(run_dir: str | Path) -> dict[str, np.ndarray]:
    """Columns of ``history.csv`` as arrays."""
    data = np.genfromtxt(Path(run_dir) / "history.csv", delimiter=",", names=True)
    return {name: np.atleast_1d(data[name]) for name in data.dtype.names}


def _pick_snapshots(snaps: list[dict], x_peak: float | None, n: int = 5) -> list[dict]:
    """End of hold, the snapshot nearest the peak and evenly spaced ones in between."""
    if len(snaps) <= n:
        return snaps
    idx = {0, len(snaps) - 1}
    if x_peak is not None:
        idx.add(int(np.argmin([abs(s["x_m"] - x_peak) for s in snaps])))
    for k in np.linspace(0, len(snaps) - 1, n).round().astype(int):
        if len(idx) < n:
            idx.add(int(k))
    return [snaps[i] for i in sorted(idx)]


def plot_run(run_dir: str | Path, out: str | Path | None = None, window: float = 30e-6) -> Path:
    """Draw F_L vs lateral travel and eps_xx snapshots of a finished run.

    Parameters
    ----------
    run_dir : path
        Output directory of ``fem run``.
    out : path, optional
        Figure file (default ``run_dir/fig3.png``).
    window : float
        Width of the snapshot window around the probe in m.

    Returns
    -------
    Path
        The written figure.
    """
    import h5py
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Circle

    run_dir = Path(run_dir)
    h = read_history(run_dir)
    with h5py.File(run_dir / "result.h5", "r") as f:
        R = float(f.attrs["radius_m"])
        pts, cells = f["mesh/points"][()], f["mesh/cells"][()]
        snaps = []
        for key in sorted(f["snapshots"]):
            g = f["snapshots"][key]
            snaps.append({**{k: g.attrs[k] for k in g.attrs},
                          **{k: g[k][()] for k in ("displacement", "log_strain_xx")}})
    slide = h["x_m"] > 0
    x_peak = float(h["x_m"][slide][np.argmax(h["F_lateral_N"][slide])]) if slide.any() else None
    chosen = _pick_snapshots(snaps, x_peak)
    fig = plt.figure(figsize=(12, 1.9 * len(chosen) + 1.2), constrained_layout=True)
    gs = fig.add_gridspec(len(chosen), 2, width_ratios=[1.5, 1])
    ax = fig.add_subplot(gs[:, 1])
    ax.plot(h["x_m"][slide] * 1e6, h["F_lateral_N"][slide] * 1e6, "k-")
    for k, s in enumerate(chosen):
        j = np.argmin(abs(h["time_s"] - s["time_s"]))
        ax.plot(h["x_m"][j] * 1e6, h["F_lateral_N"][j] * 1e6, "o", color="C3")
        ax.annotate(str(k + 1), (h["x_m"][j] * 1e6, h["F_lateral_N"][j] * 1e6),
                    textcoords="offset points", xytext=(4, 4))
    ax.set_xlabel("lateral displacement x (µm)")
    ax.set_ylabel("lateral force $F_L$ (µN, line force × 2R)")
    ax.set_title("c) $F_L$ vs x")
    lim = max(0.05, max(np.abs(s["log_strain_xx"]).max() for s in chosen))
    lim = min(lim, 1.0)
    for k, s in enumerate(chosen):
        a = fig.add_subplot(gs[k, 0])
        xy = pts + s["displacement"]
        cx, cz = float(s["x_m"]), R - float(s["z_m"])
        poly = xy[cells]
        keep = (np.abs(poly[:, :, 0].mean(axis=1) - cx) < window) & (
            poly[:, :, 1].mean(axis=1) > -window / 2)
        pc = PolyCollection(poly[keep] * 1e6, array=s["log_strain_xx"][keep], cmap="jet",
                            edgecolors="none")
        pc.set_clim(-lim, lim)
        a.add_collection(pc)
        a.add_patch(Circle((cx * 1e6, cz * 1e6), R * 1e6, color="0.6", zorder=3))
        a.set_xlim((cx - window / 2) * 1e6, (cx + window / 2) * 1e6)
        a.set_ylim(-window / 5 * 1e6, 0.6 * R * 1e6)
        a.set_aspect("equal")
        a.set_title(f"{k + 1}: {s['label']}, x = {s['x_m'] * 1e6:.2f} µm", fontsize=9)
        a.set_ylabel("y (µm)")
    a.set_xlabel("x (µm)")
    fig.colorbar(pc, ax=fig.axes[1:], location="left", shrink=0.5,
                 label=r"$\varepsilon_{xx}$ (LE11)")
    out = Path(out) if out else run_dir / "fig3.png"
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out
