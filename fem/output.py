"""Run output: ``summary.json``, ``history.csv`` and ``result.h5`` (SI units).

Forces: the model gives line forces (N/m); like the paper, the *total* force is the
line force times the probe diameter (2R = 17 um), reported in N.

``history.csv`` columns: ``time_s``, ``x_m`` (lateral probe travel), ``z_m``
(indentation depth of the probe's lowest point below the undeformed surface, positive
into the substrate), ``F_normal_N``, ``F_lateral_N`` (total forces), the line forces
``F_normal_line_N_per_m``, ``F_lateral_line_N_per_m`` and ``iterations``.

``result.h5``: ``/mesh/points`` (m), ``/mesh/cells``, ``/mesh/top``, and one group per
snapshot ``/snapshots/NNNN`` with ``displacement`` (n_nodes, 2) m, ``log_strain_xx``
(per cell, Gauss mean of LE11), ``pressure`` (per cell, Pa, positive in compression),
``surface`` (deformed top-surface coordinates, m) and attributes ``time_s``, ``x_m``,
``z_m``, ``label``.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Recorder", "write_outputs"]

HISTORY_COLUMNS = ["time_s", "x_m", "z_m", "F_normal_N", "F_lateral_N",
                   "F_normal_line_N_per_m", "F_lateral_line_N_per_m", "iterations"]


@dataclass
class Recorder:
    """Collects history rows and field snapshots of converged increments.

    Parameters
    ----------
    built : fem.scene.Built
        The model being run.
    snapshot_interval : float
        Probe travel between slide snapshots in m.
    """

    built: object
    snapshot_interval: float = 1e-6
    rows: list = field(default_factory=list)
    snapshots: list = field(default_factory=list)
    _next_snap_x: float = 0.0

    def __post_init__(self):
        self._next_snap_x = self.snapshot_interval

    def kinematics(self, t: float) -> tuple[float, float]:
        """Lateral travel and indentation depth of the probe (m) at time ``t``."""
        c = self.built.path.position(t)
        return float(c[0]), float(self.built.probe.radius - c[1])

    def __call__(self, t: float, u: np.ndarray, iterations: int) -> None:
        """Record a converged increment (the solver's ``on_converged`` hook)."""
        probe = self.built.probe
        fl, fn = probe.line_force(u)
        x, z = self.kinematics(t)
        d = 2 * probe.radius
        self.rows.append([t, x, z, fn * d, fl * d, fn, fl, iterations])
        path = self.built.path
        ends = {ph.t1: ph.name for ph in path.phases}
        label = next((f"end of {name}" for t1, name in ends.items()
                      if abs(t - t1) <= 1e-9 * max(1.0, t1)), None)
        if label is None and path.phase_at(t).name == "slide" and x >= self._next_snap_x - 1e-12:
            label = f"slide {x * 1e6:.2f} um"
        if label is not None:
            while self._next_snap_x <= x + 1e-12:
                self._next_snap_x += self.snapshot_interval
            self.snapshot(t, u, label)

    def snapshot(self, t: float, u: np.ndarray, label: str) -> None:
        """Store the fields of state ``u`` at time ``t``."""
        mesh = self.built.mesh
        f = self.built.solid.fields(u)
        x, z = self.kinematics(t)
        uu = u.reshape(-1, 2)
        self.snapshots.append({
            "time_s": t, "x_m": x, "z_m": z, "label": label,
            "displacement": uu.copy(),
            "log_strain_xx": f["log_strain_xx"], "pressure": f["pressure"],
            "surface": mesh.points[mesh.top] + uu[mesh.top],
            "volume_error": float(np.abs(f["Jbar"] - 1).max()),
        })

    def history(self) -> np.ndarray:
        return np.array(self.rows, dtype=float).reshape(-1, len(HISTORY_COLUMNS))


def summary(built, result, recorder: Recorder) -> dict:
    """Summary numbers of a run (forces in N, lengths in m)."""
    h = recorder.history()
    slide = np.array([built.path.phase_at(t).name == "slide" for t in h[:, 0]], dtype=bool)
    out = {"success": bool(result.success), "message": result.message,
           "scene": built.scene.source}
    if slide.any():
        k = np.flatnonzero(slide)[np.argmax(h[slide, 4])]
        out["F_peak_N"], out["x_peak_m"] = float(h[k, 4]), float(h[k, 1])
    else:
        out["F_peak_N"], out["x_peak_m"] = None, None
    hold = [ph for ph in built.path.phases if ph.name in ("hold", "approach")][-1]
    at = np.flatnonzero(np.isclose(h[:, 0], hold.t1, rtol=1e-9, atol=0)) if len(h) else []
    out["F_normal_end_of_hold_N"] = float(h[at[0], 3]) if len(at) else None
    out["F_normal_max_N"] = float(h[:, 3].max()) if len(h) else None
    u = result.u
    out["volume_error_max"] = float(np.abs(built.solid.fields(u)["Jbar"] - 1).max())
    out.update(
        dofs=int(built.mesh.n_dofs), free_dofs=int(built.model.free.sum()),
        elements=int(built.mesh.n_cells), mesh=built.mesh.describe(),
        increments=int(result.increments), newton_iterations=int(result.newton_iterations),
        cutbacks=int(result.cutbacks), final_time_s=float(result.time),
        wall_time_s=float(result.wall_time), linear_solver=built.model.linear.name,
        timings_s={k: float(v) for k, v in vars(built.model.timings).items()},
    )
    return out


def write_outputs(out_dir: str | Path, built, result, recorder: Recorder) -> dict:
    """Write ``summary.json``, ``history.csv`` and ``result.h5``; return the summary."""
    import h5py

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not recorder.snapshots or recorder.snapshots[-1]["time_s"] != result.time:
        recorder.snapshot(result.time, result.u, "final" if result.success else "last converged")
    s = summary(built, result, recorder)
    (out / "summary.json").write_text(json.dumps(s, indent=2) + "\n")
    with open(out / "history.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HISTORY_COLUMNS)
        for row in recorder.history():
            w.writerow([f"{v:.9g}" for v in row[:-1]] + [int(row[-1])])
    mesh = built.mesh
    with h5py.File(out / "result.h5", "w") as f:
        f.attrs["radius_m"] = built.probe.radius
        f.attrs["summary"] = json.dumps(s)
        g = f.create_group("mesh")
        g["points"], g["cells"], g["top"] = mesh.points, mesh.cells, mesh.top
        snaps = f.create_group("snapshots")
        for i, sn in enumerate(recorder.snapshots):
            gi = snaps.create_group(f"{i:04d}")
            for key in ("displacement", "log_strain_xx", "pressure", "surface"):
                gi.create_dataset(key, data=sn[key], compression="gzip")
            for key in ("time_s", "x_m", "z_m", "label", "volume_error"):
                gi.attrs[key] = sn[key]
    return s
