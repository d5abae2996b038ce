"""A finished fem run as one typed record: history, summary, snapshots and the scene.

A result folder (``fem run SCENE --out DIR`` or a :class:`~afmconfocal.simulate.SceneStore`
entry) holds ``summary.json``, ``history.csv`` and ``result.h5`` (see :mod:`fem.post.output`).
The scene comes from ``scene.json`` beside them (the store's layout) or from the TOML
path ``summary["scene"]``; the virtual instruments need it for the probe path (phase
times), the substrate (shear modulus, Prony series) and the interface (σ_max, δ_f).

**2D → 3D.** fem computes plane-strain line forces (N/m); like the paper, and like
``F_normal_N`` / ``F_lateral_N`` in ``history.csv``, the force on the sphere is the line
force times the probe diameter, ``F = 2R · f_line`` (:func:`line_to_total`).
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["FemResult", "Snapshot", "load_result", "line_to_total", "ResultError",
           "write_trimmed_result"]

_HISTORY_NEEDED = ("time_s", "x_m", "z_m", "F_normal_line_N_per_m", "F_lateral_line_N_per_m",
                   "fold_size_m")


class ResultError(ValueError):
    """A fem result folder that cannot be used; the message names the file and the key."""


def line_to_total(line_force_N_per_m: np.ndarray | float, radius_m: float) -> np.ndarray:
    """The project's 2D → 3D conversion: force on the sphere = line force × diameter (N)."""
    return np.asarray(line_force_N_per_m, dtype=float) * 2.0 * radius_m


@dataclass(frozen=True)
class Snapshot:
    """One stored field snapshot (SI units, fem's mesh coordinates: surface at y = 0).

    Attributes
    ----------
    index : int
        Position in ``/snapshots``.
    time_s, x_m, z_m : float
        Time, probe travel and probe depth (lowest point below the undeformed surface).
    label : str
        fem's label (``end of hold``, ``slide 1.25 um``, ``final``…).
    displacement : ndarray, shape (n_nodes, 2)
        Nodal displacement, m.
    """

    index: int
    time_s: float
    x_m: float
    z_m: float
    label: str
    displacement: np.ndarray


@dataclass(frozen=True)
class FemResult:
    """A finished fem run.

    Attributes
    ----------
    path : Path
        The result folder.
    scene : dict
        The scene's TOML tables (SI units).
    summary : dict
        ``summary.json``.
    history : DataFrame
        ``history.csv`` (columns of :data:`fem.post.output.HISTORY_COLUMNS`).
    radius_m : float
        Probe radius.
    points, cells, top : ndarray
        Reference mesh nodes (m), quadrilateral cells (node indices), top-surface nodes
        (left to right).
    """

    path: Path
    scene: dict
    summary: dict
    history: pd.DataFrame
    radius_m: float
    points: np.ndarray
    cells: np.ndarray
    top: np.ndarray

    @property
    def name(self) -> str:
        return self.path.name

    def fem_scene(self):
        """The scene as a :class:`fem.problem.scene.Scene` (Prony path resolved; a store
        entry's ``meta`` table left out)."""
        from fem.problem.scene import Scene

        return Scene.from_dict({k: v for k, v in self.scene.items() if k != "meta"},
                               source=str(self.path / "scene.json"))

    def phases(self) -> dict[str, tuple[float, float]]:
        """``{name: (t0, t1)}`` of the probe path's phases (approach, hold, slide, retract),
        a hold split into sub-holds joined; clipped to the end of the history (a run
        stopped early by ``[loading] stop``)."""
        from fem.problem.scene import make_path

        sc = self.fem_scene()
        n_hold = sc.material.hold_increments if sc.material.prony else 1
        out: dict[str, tuple[float, float]] = {}
        t_end = float(self.history["time_s"].iloc[-1])
        for ph in make_path(sc, n_hold).phases:
            t0, t1 = out.get(ph.name, (ph.t0, ph.t1))
            t0, t1 = min(t0, ph.t0), max(t1, ph.t1)
            if t0 < t_end - 1e-12 and t1 > t0:
                out[ph.name] = (float(t0), float(min(t1, t_end)))
        return out

    @property
    def shear_modulus_Pa(self) -> float:
        """Long-term shear modulus of the substrate (G∞ of a Prony file, else μ), Pa."""
        p = self.prony()
        return float(p["G_inf"]) if p else float(self.scene["material"]["shear_modulus"])

    def prony(self) -> dict | None:
        """``{"G_inf", "G", "tau"}`` of the substrate's Prony file (None: elastic)."""
        name = self.scene.get("material", {}).get("prony")
        if not name:
            return None
        from fem.physics.viscoelastic import read_prony

        for base in (self.path, Path.cwd()):
            p = Path(name) if Path(name).is_absolute() else base / name
            if p.is_file():
                return read_prony(p)
        raise ResultError(f"{self.path / 'scene.json'}: [material] prony file {name!r} not "
                          "found (relative to the result folder or the working folder)")

    @property
    def W_ad_J_m2(self) -> float | None:
        """``σ_max δ_f / 2`` of the cohesive interface (None without one), J/m²."""
        itf = self.scene.get("interface") or {}
        if not itf:
            return None
        return 0.5 * float(itf["sigma_max"]) * float(itf["delta_f"])

    @property
    def n_snapshots(self) -> int:
        import h5py

        with h5py.File(self.path / "result.h5", "r") as f:
            return len(f["snapshots"])

    def snapshots(self) -> list[Snapshot]:
        """Every snapshot, in order."""
        import h5py

        out = []
        with h5py.File(self.path / "result.h5", "r") as f:
            for i, key in enumerate(sorted(f["snapshots"])):
                g = f["snapshots"][key]
                a = g.attrs
                label = a["label"]
                out.append(Snapshot(i, float(a["time_s"]), float(a["x_m"]), float(a["z_m"]),
                                    label.decode() if isinstance(label, bytes) else str(label),
                                    np.asarray(g["displacement"], dtype=float)))
        return out

    def _column(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(time, values) of a history column with the start state (t = 0: no force, the
        probe ``initial_gap`` above the surface) put in front when the history lacks it."""
        h = self.history
        t = h["time_s"].to_numpy(float)
        v = h[name].to_numpy(float)
        if t[0] > 0:
            start = {"x_m": 0.0,
                     "z_m": -float(self.scene["loading"].get("initial_gap", 0.0))}.get(name, 0.0)
            t, v = np.concatenate([[0.0], t]), np.concatenate([[start], v])
        return t, v

    def force_at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lateral, normal) force on the sphere at times ``t_s`` (N), linear between the
        converged increments of the history; 2D → 3D by :func:`line_to_total`."""
        t, fl = self._column("F_lateral_line_N_per_m")
        _, fn = self._column("F_normal_line_N_per_m")
        return (np.interp(t_s, t, line_to_total(fl, self.radius_m)),
                np.interp(t_s, t, line_to_total(fn, self.radius_m)))

    def kinematics_at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(probe travel x, probe depth z) at times ``t_s`` (m)."""
        t, x = self._column("x_m")
        _, z = self._column("z_m")
        return np.interp(t_s, t, x), np.interp(t_s, t, z)

    @property
    def peak_reached(self) -> bool:
        """True when the slide passed its static-friction peak: the run was stopped after
        the peak (``[loading] stop``) or F_L fell 10 % below F_peak after it."""
        x_peak, F_peak = self.summary.get("x_peak_m"), self.summary.get("F_peak_N")
        if x_peak is None or F_peak is None:
            return False
        h = self.history
        after = h[h["x_m"] > x_peak]
        return bool(len(after) and after["F_lateral_N"].min() < 0.9 * F_peak)


def _scene(path: Path, summary: dict) -> dict:
    sj = path / "scene.json"
    if sj.is_file():
        try:
            return json.loads(sj.read_text())
        except ValueError as exc:
            raise ResultError(f"{sj}: not JSON ({exc})") from None
    src = summary.get("scene") or ""
    p = Path(src)
    if src and not p.is_absolute():
        p = path / src if (path / src).is_file() else Path.cwd() / src
    if src and p.is_file():
        with open(p, "rb") as fh:
            return tomllib.load(fh)
    raise ResultError(f"{path}: no scene.json and summary.json 'scene' ({src!r}) is not a "
                      "readable TOML file; the virtual lab needs the scene")


def load_result(path: str | Path) -> FemResult:
    """Read a fem result folder.

    Raises
    ------
    ResultError
        A missing file, a missing history column or scene table (the message names it).
    """
    path = Path(path)
    for name in ("summary.json", "history.csv", "result.h5"):
        if not (path / name).is_file():
            raise ResultError(f"{path}: no {name} (not a finished fem run)")
    try:
        summary = json.loads((path / "summary.json").read_text())
    except ValueError as exc:
        raise ResultError(f"{path / 'summary.json'}: not JSON ({exc})") from None
    history = pd.read_csv(path / "history.csv")
    missing = [c for c in _HISTORY_NEEDED if c not in history]
    if missing:
        raise ResultError(f"{path / 'history.csv'}: missing columns {', '.join(missing)}")
    if len(history) < 2:
        raise ResultError(f"{path / 'history.csv'}: fewer than 2 rows")
    scene = _scene(path, summary)
    for table, key in (("geometry", "radius"), ("material", "shear_modulus"),
                       ("loading", "slide_speed"), ("loading", "approach_speed")):
        if key not in scene.get(table, {}):
            raise ResultError(f"{path}: scene [{table}] has no {key}")
    import h5py

    with h5py.File(path / "result.h5", "r") as f:
        try:
            points = np.asarray(f["mesh/points"], float)
            cells = np.asarray(f["mesh/cells"], np.int64)
            top = np.asarray(f["mesh/top"], np.int64)
            radius = float(f.attrs.get("radius_m", scene["geometry"]["radius"]))
        except KeyError as exc:
            raise ResultError(f"{path / 'result.h5'}: missing {exc}") from None
    return FemResult(path, scene, summary, history, radius, points, cells, top)


def write_trimmed_result(result: FemResult, out_dir: str | Path, *, every: int = 1,
                         from_x_m: float | None = None) -> Path:
    """Write a small copy of ``result`` holding only what the virtual lab needs.

    ``summary.json`` and ``history.csv`` as fem wrote them, ``scene.json``, and a
    ``result.h5`` with the mesh and, of the snapshots, only the displacement (float32) of
    every ``every``-th slide snapshot from ``from_x_m`` of travel on (with the end of the
    hold when it is kept); the scene's ``[output] snapshot_interval`` is scaled by
    ``every`` so that the stack keeps one frame per stored snapshot. About 20 KB per
    snapshot of a 2000-element mesh (gzip), against ~85 KB in fem's file.

    Returns
    -------
    Path
        The folder written.
    """
    import copy
    import shutil

    import h5py

    from afmconfocal.util.atomic import write_text, write_with

    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    snaps = result.snapshots()
    t_s0 = result.phases().get("slide", (0.0, 0.0))[0]
    slide = [s for s in snaps if s.time_s > t_s0 + 1e-9
             and (from_x_m is None or s.x_m >= from_x_m - 1e-12)]
    if from_x_m is None:  # the end of the hold is frame 0: keep travels every·k intervals
        keep = ([s for s in snaps if abs(s.time_s - t_s0) <= 1e-9 * max(1.0, t_s0)]
                + slide[every - 1::every])
    else:
        keep = slide[::every]

    def write(tmp: Path) -> None:
        kw = {"compression": "gzip", "compression_opts": 9, "shuffle": True}
        with h5py.File(tmp, "w") as f:
            f.attrs["radius_m"] = result.radius_m
            f.attrs["trimmed_from"] = result.name  # the source result folder's name
            g = f.create_group("mesh")
            for name, data in (("points", result.points), ("cells", result.cells),
                               ("top", result.top)):
                g.create_dataset(name, data=data, **kw)
            sg = f.create_group("snapshots")
            for i, sn in enumerate(keep):
                gi = sg.create_group(f"{i:04d}")
                gi.create_dataset("displacement", data=sn.displacement.astype(np.float32), **kw)
                for key, v in (("time_s", sn.time_s), ("x_m", sn.x_m), ("z_m", sn.z_m),
                               ("label", sn.label)):
                    gi.attrs[key] = v

    write_with(out / "result.h5", write)
    for name in ("summary.json", "history.csv"):
        if (result.path / name).resolve() != (out / name).resolve():
            shutil.copyfile(result.path / name, out / name)
    scene = copy.deepcopy(result.scene)
    out_t = scene.setdefault("output", {})
    out_t["snapshot_interval"] = float(out_t.get("snapshot_interval", 1e-6)) * every
    write_text(out / "scene.json", json.dumps(scene, indent=1) + "\n")
    return out
