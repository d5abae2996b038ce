"""Run output: ``summary.json``, ``history.csv`` and ``result.h5`` (SI units).

Forces: the model gives line forces (N/m); like the paper, the *total* force is the
line force times the probe diameter (2R = 17 um), reported in N.

``history.csv`` columns: ``time_s``, ``x_m`` (lateral probe travel), ``z_m``
(indentation depth of the probe's lowest point below the undeformed surface, positive
into the substrate), ``F_normal_N``, ``F_lateral_N`` (total forces), the line forces
``F_normal_line_N_per_m``, ``F_lateral_line_N_per_m``, ``fold_size_m`` (largest
self-contact run, any size; 0 without self-contact), ``iterations`` and ``wall_s`` (wall
clock since the recorder was made, at that increment's convergence: what each stretch of
the path costs). Forces are the probe's contact plus, when present, its cohesive bonds.

With the physics items, ``summary.json`` also has ``fold_detected``,
``fold_size_max_m``, ``fold_nucleation_x_m``, ``fold_release_x_m``, ``fold_events``,
``fold_size_at_peak_m`` and ``fold_before_peak`` (a fold nucleated at or before F_peak)
(see :mod:`fem.physics.folds`), ``damping_energy_fraction`` (damping dissipation over the
external work; 0 without damping), ``cohesive_dissipation_J_per_m`` and ``W_ad_J_m2``;
``F_peak_N`` is then the peak before the first fold release; ``wall_time_to_peak_s`` is
the wall clock at the converged increment of ``F_peak_N``. ``element`` names the
substrate element; with the 1-point element (``q1p0r``) the summary also has
``hourglass_energy_fraction_max`` (largest hourglass / substrate strain energy over the
converged increments whose strain energy is at least 10 % of the run's largest),
``hourglass_energy_fraction_at_peak`` and ``hourglass_energy_fraction_final``. ``kernel`` says
which substrate kernel ran (``numba``, compiled, or ``numpy``; :mod:`fem.physics.continuum_kernel`)
and ``linear_solver_threads`` how many threads the linear solver used. All files
are written atomically (temporary file beside the target, then ``os.replace``).

``result.h5``: ``/mesh/points`` (m), ``/mesh/cells``, ``/mesh/top``, and one group per
snapshot ``/snapshots/NNNN`` with ``displacement`` (n_nodes, 2) m, ``log_strain_xx``
(per cell, Gauss mean of LE11), ``pressure`` (per cell, Pa, positive in compression),
``surface`` (deformed top-surface coordinates, m) and attributes ``time_s``, ``x_m``,
``z_m``, ``label``.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fem.problem.spec import default

__all__ = ["Recorder", "atomic_path", "write_outputs"]

HISTORY_COLUMNS = ["time_s", "x_m", "z_m", "F_normal_N", "F_lateral_N",
                   "F_normal_line_N_per_m", "F_lateral_line_N_per_m", "fold_size_m",
                   "iterations", "wall_s"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(target: str | Path):
    """Yield a temporary path beside ``target``; ``os.replace`` it onto ``target`` on success."""
    target = Path(target)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs follow the umask
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def line_forces(built, u: np.ndarray) -> tuple[float, float]:
    """(lateral, normal) line forces of the probe (contact + cohesion) in N/m."""
    fl, fn = built.probe.line_force(u)
    coh = built.item("cohesive") if hasattr(built, "item") else None
    if coh is not None:
        cl, cn = coh.line_force(u)
        fl, fn = fl + cl, fn + cn
    return fl, fn


@dataclass
class Recorder:
    """Collects history rows and field snapshots of converged increments.

    Parameters
    ----------
    built : fem.problem.scene.Built
        The model being run.
    snapshot_interval : float, optional
        Probe travel between slide snapshots in m (default: the scene's ``[output]``).

    Notes
    -----
    The scene's ``[loading] stop`` may end a run early (the call then returns the
    reason, which the solver reports): ``"end"`` (default) runs the whole path;
    ``"release"`` stops at the first fold release; ``"peak"`` also stops once the
    lateral force during the slide has fallen ``peak_drop`` (``[loading]``, see
    :mod:`fem.problem.spec`) below its running maximum, i.e. when the static-friction peak has
    passed.
    """

    built: object
    snapshot_interval: float | None = None
    rows: list = field(default_factory=list)
    snapshots: list = field(default_factory=list)
    _next_snap_x: float = 0.0
    work: float = 0.0

    def __post_init__(self):
        if self.snapshot_interval is None:  # the scene's [output], else its default
            out = getattr(getattr(self.built, "scene", None), "output", None)
            self.snapshot_interval = (out.snapshot_interval if out is not None
                                      else default("output", "snapshot_interval"))
        self._next_snap_x = self.snapshot_interval
        ld = getattr(getattr(self.built, "scene", None), "loading", None)
        self.stop = ld.stop if ld is not None else default("loading", "stop")
        self.peak_drop = ld.peak_drop if ld is not None else default("loading", "peak_drop")
        self._fl_max = 0.0
        self._t0 = time.perf_counter()
        solid = getattr(self.built, "solid", None)
        #: (strain, hourglass) energies in J/m per row (1-point element only)
        self.energies = [] if getattr(solid, "hourglass", None) is not None else None

    def kinematics(self, t: float) -> tuple[float, float]:
        """Lateral travel and indentation depth of the probe (m) at time ``t``."""
        c = self.built.path.position(t)
        return float(c[0]), float(self.built.probe.radius - c[1])

    def __call__(self, t: float, u: np.ndarray, iterations: int) -> str | None:
        """Record a converged increment (the solver's ``on_converged`` hook).

        Returns the reason to stop the run early (see the class notes), else None.
        """
        probe = self.built.probe
        fl, fn = line_forces(self.built, u)
        x, z = self.kinematics(t)
        d = 2 * probe.radius
        folds = getattr(self.built, "folds", None)
        if folds is not None:
            folds(t, u, iterations, lateral_force=fl)
        self._external_work(u, fl, fn)
        fold = folds.sizes[-1] if folds is not None else 0.0
        if self.energies is not None:
            e = self.built.solid.energies(u)
            self.energies.append((e["strain"], e["hourglass"]))
        self.rows.append([t, x, z, fn * d, fl * d, fn, fl, fold, iterations,
                          time.perf_counter() - self._t0])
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
        return self._stop_reason(folds, path.phase_at(t).name == "slide", fl)

    def _stop_reason(self, folds, sliding: bool, fl: float) -> str | None:
        if self.stop == "end":
            return None
        if folds is not None and folds.first("release") is not None:
            return "first fold released"
        if self.stop == "peak" and sliding:
            self._fl_max = max(self._fl_max, fl)
            if self._fl_max > 0 and fl < (1 - self.peak_drop) * self._fl_max:
                return f"lateral force {self.peak_drop:.0%} below its peak"
        return None

    def _external_work(self, u: np.ndarray, fl: float, fn: float) -> None:
        """Trapezoidal work of the probe force along its path (J/m)."""
        c = self.built.path.position(self.rows[-1][0]) if self.rows else None
        c1 = self.built.probe.centre.copy()
        if c is not None:
            f0 = np.array([self.rows[-1][6], -self.rows[-1][5]])
            f1 = np.array([fl, -fn])
            self.work += float(0.5 * (f0 + f1) @ (c1 - c))
        self._last_c = c1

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
            "damage": self._damage(),
            "volume_error": float(np.abs(f["Jbar"] - 1).max()),
        })

    def _damage(self) -> np.ndarray:
        coh = self.built.item("cohesive") if hasattr(self.built, "item") else None
        n = len(self.built.mesh.top)
        return coh.state()["damage"] if coh is not None else np.zeros(n)

    def history(self) -> np.ndarray:
        return np.array(self.rows, dtype=float).reshape(-1, len(HISTORY_COLUMNS))


def summary(built, result, recorder: Recorder) -> dict:
    """Summary numbers of a run (forces in N, lengths in m)."""
    h = recorder.history()
    slide = np.array([built.path.phase_at(t).name == "slide" for t in h[:, 0]], dtype=bool)
    out = {"success": bool(result.success), "message": result.message,
           "scene": built.scene.source}
    folds = getattr(built, "folds", None)
    fs = folds.summary() if folds is not None else None
    if fs is not None and fs["fold_release_x_m"] is not None:
        slide &= h[:, 1] <= fs["fold_release_x_m"] + 1e-15  # peak before the first release
    if slide.any():
        k = np.flatnonzero(slide)[np.argmax(h[slide, 4])]
        out["F_peak_N"], out["x_peak_m"] = float(h[k, 4]), float(h[k, 1])
        out["wall_time_to_peak_s"] = float(h[k, 9])
    else:
        out["F_peak_N"], out["x_peak_m"], out["wall_time_to_peak_s"] = None, None, None
    hold = [ph for ph in built.path.phases if ph.name in ("hold", "approach")][-1]
    at = np.flatnonzero(np.isclose(h[:, 0], hold.t1, rtol=1e-9, atol=0)) if len(h) else []
    out["F_normal_end_of_hold_N"] = float(h[at[0], 3]) if len(at) else None
    out["F_normal_max_N"] = float(h[:, 3].max()) if len(h) else None
    if fs is not None:
        out.update(fs)
        # the paper's Fig. 5 quantities: the fold at the peak, and whether one formed first
        nuc = fs["fold_nucleation_x_m"]
        if out["x_peak_m"] is not None:
            out["fold_size_at_peak_m"] = float(h[k, 7])
            out["fold_before_peak"] = nuc is not None and nuc <= out["x_peak_m"] + 1e-15
    damp = built.item("damping") if hasattr(built, "item") else None
    out["damping_energy_fraction"] = (float(damp.dissipated / recorder.work)
                                      if damp is not None and recorder.work > 0 else 0.0)
    if damp is not None:
        out["damping_scale_max"] = float(damp.scale_max)  # adaptive damping's largest factor
    coh = built.item("cohesive") if hasattr(built, "item") else None
    if coh is not None:
        out["W_ad_J_m2"] = coh.adhesion_energy
        out["cohesive_dissipation_J_per_m"] = coh.dissipated
    out["external_work_J_per_m"] = recorder.work
    out["items"] = sorted((built.extras or {}).keys()) if hasattr(built, "extras") else []
    u = result.u
    out["volume_error_max"] = float(np.abs(built.solid.fields(u)["Jbar"] - 1).max())
    out["element"] = str(built.solid.element)
    if getattr(recorder, "energies", None):
        k_peak = k if out["x_peak_m"] is not None else None
        out.update(hourglass_summary(np.array(recorder.energies), k_peak))
    out.update(
        dofs=int(built.mesh.n_dofs), free_dofs=int(built.model.free.sum()),
        elements=int(built.mesh.n_cells), mesh=built.mesh.describe(),
        increments=int(result.increments), newton_iterations=int(result.newton_iterations),
        cutbacks=int(result.cutbacks), cutback_reasons=dict(getattr(result, "failures", {})),
        relaxed_increments=int(getattr(result, "relaxed", 0)),
        final_time_s=float(result.time),
        wall_time_s=float(result.wall_time), linear_solver=built.model.linear.name,
        linear_solver_threads=int(built.model.linear.threads),
        kernel=str(built.solid.kernel),
        timings_s={k: float(v) for k, v in vars(built.model.timings).items()},
    )
    return out


def hourglass_summary(energies: np.ndarray, peak: int | None) -> dict:
    """Hourglass energy over substrate strain energy: largest (over increments with at
    least 10 % of the largest strain energy), at the F_L peak and at the end."""
    strain, hg = energies[:, 0], energies[:, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(strain > 0, hg / np.where(strain > 0, strain, 1.0), 0.0)
    sel = strain >= 0.1 * strain.max() if strain.max() > 0 else np.zeros(len(strain), bool)
    out = {"hourglass_energy_fraction_max": float(frac[sel].max()) if sel.any() else 0.0,
           "hourglass_energy_fraction_final": float(frac[-1]),
           "hourglass_energy_fraction_at_peak": None if peak is None else float(frac[peak])}
    return out


def write_outputs(out_dir: str | Path, built, result, recorder: Recorder) -> dict:
    """Write ``summary.json``, ``history.csv`` and ``result.h5``; return the summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not recorder.snapshots or recorder.snapshots[-1]["time_s"] != result.time:
        recorder.snapshot(result.time, result.u, "final" if result.success else "last converged")
    s = summary(built, result, recorder)
    # one commit step: all three are written into a temporary folder, then moved in,
    # summary.json last (it marks a finished run); a failure leaves the old ones intact
    _clean_stale(out)
    tmp = Path(tempfile.mkdtemp(prefix=f".fem-outputs-{os.getpid()}-", dir=out))
    try:
        _write_all(tmp, built, s, recorder)
        for name in ("result.h5", "history.csv", "summary.json"):
            os.chmod(tmp / name, 0o666 & ~_umask())
            os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return s


def _clean_stale(out: Path) -> None:
    """Remove the temporary output folders of killed runs (their process is gone)."""
    for p in out.glob(".fem-outputs-*-*"):
        try:
            pid = int(p.name.split("-")[2])
            os.kill(pid, 0)
        except ProcessLookupError:
            shutil.rmtree(p, ignore_errors=True)
        except (ValueError, IndexError, PermissionError):
            continue


def _write_all(out: Path, built, s: dict, recorder: Recorder) -> None:
    import h5py

    (out / "summary.json").write_text(json.dumps(s, indent=2) + "\n")
    with open(out / "history.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HISTORY_COLUMNS)
        for row in recorder.history():
            w.writerow([f"{v:.9g}" for v in row[:-2]] + [int(row[-2]), f"{row[-1]:.6g}"])
    mesh = built.mesh
    with h5py.File(out / "result.h5", "w") as f:
        f.attrs["radius_m"] = built.probe.radius
        f.attrs["summary"] = json.dumps(s)
        g = f.create_group("mesh")
        g["points"], g["cells"], g["top"] = mesh.points, mesh.cells, mesh.top
        snaps = f.create_group("snapshots")
        for i, sn in enumerate(recorder.snapshots):
            gi = snaps.create_group(f"{i:04d}")
            for key in ("displacement", "log_strain_xx", "pressure", "surface", "damage"):
                gi.create_dataset(key, data=sn[key], compression="gzip")
            for key in ("time_s", "x_m", "z_m", "label", "volume_error"):
                gi.attrs[key] = sn[key]
