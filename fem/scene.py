"""Scene files (TOML, SI units) and the model they describe.

A scene lists the tables below; missing optional keys take the defaults shown::

    [geometry]  radius, substrate_width, substrate_thickness
    [material]  shear_modulus, bulk_ratio = 5000 (kappa / mu)
    [loading]   depth, approach_speed, hold, slide_speed, slide_distance, initial_gap = 0,
                retract_distance = 0 (pull-off after the slide), retract_speed =
                approach_speed, stop = "end" | "peak" | "release" (end the run at the
                first fold release, or also once F_L fell peak_drop = 0.25 below its
                peak; see fem.output.Recorder)
    [mesh]      surface_element, growth = 1.15, max_element = thickness / 12,
                fine_margin = 4e-6, fine_depth = depth + 1e-6, shift = 0 (moves the
                fine band and its grid lines along x relative to the probe: an
                ensemble of sub-element shifts measures how much a result depends on
                where the nodes happen to lie), element = "q1p0" | "q1p0r"
                (substrate element, fem.solid.ELEMENTS: Q1/P0 mean dilatation, or the
                1-point hybrid Q1/P0-R with hourglass control, the CPE4RH analogue),
                hourglass_scale = 1 (q1p0r: multiplier of the bending-exact hourglass
                stiffness, fem.hourglass)
    [boundary]  bottom = "fixed" | "roller" ; sides = "roller" | "fixed" | "free"
    [contact]   penalty = 100 (eps_n in units of mu / h_min), curvature = "converged"
    [solver]    initial_increment, max_increment, min_increment (s), rtol,
                max_iterations, linear_solver = "auto" | "banded" | "superlu" | "pardiso",
                relax_below = 0 (fraction of max_increment below which an increment
                Newton fails is solved again by relaxation; 0 never), indefinite =
                "lu" | "shift" (Levenberg steps on indefinite tangents), and the
                other fields of fem.solver.SolverOptions
    [output]    snapshot_interval = 1e-6 (m of probe travel)

Physics tables (each maps to one item; a table that is absent costs nothing)::

    [material]  prony = "fit.json" (Prony material file, relative to the scene; the
                substrate then has mu = G_inf of the file, the hold is split into
                hold_increments = 12 geometrically growing increments)
    [interface] sigma_max (Pa), delta_f (m), stiffness = 2e11 (N/m^3),
                reversible = false, viscosity = 0 (s),
                tangent = "implex" | "consistent" | "secant",
                implex_tolerance = 0.05,
                shear_strength_ratio = 1, shear_stiffness_ratio = 1,
                initiation = "max_stress" | "quadratic",
                evolution = "displacement" | "bk", bk_exponent = 2,
                shear_fracture_ratio = 1 (G_IIc / G_Ic, bk only),
                separation = "euclidean" | "weighted",
                compression_damage = true                   -> fem.cohesive.MixedModeLaw
    [selfcontact] enabled = true when [interface] is given, penalty = 100 (mu / h_min)
                                                            -> fem.selfcontact
    [damping]   factor (c = factor mu / (slide_speed H)), max_scale (adaptive multiplier,
                default 1: fixed), off when absent -> fem.damping
    [layer]     thickness (m), modulus_ratio                -> fem.layer
    [folds]     min_size = 0.5e-6 (m), min_elements = 2, release_travel (m, default the
                threshold), slip_drop = 0.25 (a fold opening with F_L this fraction
                below its peak is released by slip)          -> fem.folds
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .cohesive import CohesiveInterface, MixedModeLaw
from .contact import RigidCircleContact
from .damping import ViscousDamping
from .folds import FoldTracker
from .layer import StiffLayer
from .lowrank import CoupledModel
from .mesh import Mesh, substrate_mesh
from .path import Phase, ProbePath, indent_hold_slide
from .selfcontact import SelfContact
from .solid import NearlyIncompressibleSolid, make_solid
from .solver import Model, SolverOptions
from .viscoelastic import PronyOverstress, read_prony

__all__ = ["Built", "Scene", "build", "column_ordering", "fixed_dofs", "load_scene"]

_REQUIRED = {
    "geometry": ("radius", "substrate_width", "substrate_thickness"),
    "material": ("shear_modulus",),
    "loading": ("depth", "approach_speed", "hold", "slide_speed", "slide_distance"),
    "mesh": ("surface_element",),
}


@dataclass
class Scene:
    """Parsed scene: one dict per TOML table (SI units)."""

    geometry: dict
    material: dict
    loading: dict
    mesh: dict
    boundary: dict
    contact: dict
    solver: dict
    output: dict
    interface: dict
    selfcontact: dict
    damping: dict
    layer: dict
    folds: dict
    source: str = ""

    @classmethod
    def from_dict(cls, d: dict, source: str = "") -> Scene:
        """Validate a scene mapping (raises ``ValueError`` on missing or unknown keys)."""
        for table, keys in _REQUIRED.items():
            missing = [k for k in keys if k not in d.get(table, {})]
            if missing:
                raise ValueError(f"scene: [{table}] is missing {', '.join(missing)}")
        names = {f.name for f in fields(cls)} - {"source"}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"scene: unknown tables {sorted(unknown)}")
        opts = set(SolverOptions.__dataclass_fields__)
        bad = set(d.get("solver", {})) - opts
        if bad:
            raise ValueError(f"scene: unknown [solver] keys {sorted(bad)}")
        return cls(**{n: dict(d.get(n, {})) for n in names}, source=source)

    @property
    def radius(self) -> float:
        return float(self.geometry["radius"])

    @property
    def shear_modulus(self) -> float:
        return float(self.material["shear_modulus"])


def load_scene(path: str | Path) -> Scene:
    """Read a TOML scene file."""
    with open(path, "rb") as fh:
        return Scene.from_dict(tomllib.load(fh), source=str(path))


def make_mesh(scene: Scene) -> Mesh:
    """The graded substrate mesh of a scene."""
    g, ld, m = scene.geometry, scene.loading, scene.mesh
    R, d = scene.radius, float(ld["depth"])
    half = np.sqrt(max(d * (2 * R - d), 0.0))  # geometric contact half-width
    margin = float(m.get("fine_margin", 4e-6))
    slide = float(ld.get("slide_distance", 0.0))
    shift = float(m.get("shift", 0.0))
    fine_x = (-half - margin + shift, slide + half + margin + shift)
    H = float(g["substrate_thickness"])
    return substrate_mesh(
        float(g["substrate_width"]), H, float(m["surface_element"]), fine_x,
        float(m.get("fine_depth", d + 1e-6)), float(m.get("growth", 1.15)),
        float(m.get("max_element", H / 12)),
    )


def fixed_dofs(mesh: Mesh, boundary: dict) -> np.ndarray:
    """Constrained DOFs for ``bottom`` (fixed/roller) and ``sides`` (roller/fixed/free)."""
    bottom = boundary.get("bottom", "fixed")
    sides = boundary.get("sides", "roller")
    out = []
    if bottom == "fixed":
        out += [2 * mesh.bottom, 2 * mesh.bottom + 1]
    elif bottom == "roller":
        out += [2 * mesh.bottom + 1, [2 * mesh.bottom[0]]]
    else:
        raise ValueError(f"[boundary] bottom must be 'fixed' or 'roller', not {bottom!r}")
    side_nodes = np.concatenate([mesh.left, mesh.right])
    if sides == "roller":
        out += [2 * side_nodes]
    elif sides == "fixed":
        out += [2 * side_nodes, 2 * side_nodes + 1]
    elif sides != "free":
        raise ValueError(f"[boundary] sides must be 'roller', 'fixed' or 'free', not {sides!r}")
    return np.unique(np.concatenate([np.ravel(o) for o in out])).astype(np.int64)


def column_ordering(mesh: Mesh, fixed: np.ndarray) -> np.ndarray:
    """Free DOFs numbered column by column (x outer, y inner): a band of ~2 (n_y + 1)."""
    free = np.ones(mesh.n_dofs, dtype=bool)
    free[fixed] = False
    dofs = np.flatnonzero(free)
    j, i = np.divmod(dofs // 2, mesh.nx)
    return np.lexsort((dofs % 2, j, i))


def make_path(scene: Scene, hold_increments: int = 1) -> ProbePath:
    """Approach, hold and slide of the probe centre.

    With ``hold_increments > 1`` the hold is split into that many sub-phases of
    geometrically growing length (ratio 2), so a viscoelastic hold relaxes in steps.
    """
    ld = scene.loading
    path = indent_hold_slide(
        scene.radius, float(ld["depth"]), float(ld["approach_speed"]), float(ld["hold"]),
        float(ld["slide_speed"]), float(ld["slide_distance"]), float(ld.get("initial_gap", 0.0)),
        float(ld.get("retract_distance", 0.0)),
        float(ld["retract_speed"]) if "retract_speed" in ld else None,
    )
    if hold_increments <= 1:
        return path
    phases = []
    for ph in path.phases:
        if ph.name != "hold":
            phases.append(ph)
            continue
        w = 2.0 ** np.arange(hold_increments)
        ends = ph.t0 + (ph.t1 - ph.t0) * np.cumsum(w) / w.sum()
        starts = np.concatenate([[ph.t0], ends[:-1]])
        phases += [Phase("hold", float(a), float(b), ph.start, ph.end)
                   for a, b in zip(starts, ends, strict=True)]
    return ProbePath(tuple(phases))


def solver_options(scene: Scene) -> SolverOptions:
    """Solver controls with scene overrides."""
    return SolverOptions(**scene.solver)


@dataclass
class Built:
    """Everything a run needs."""

    scene: Scene
    mesh: Mesh
    path: ProbePath
    solid: NearlyIncompressibleSolid
    probe: RigidCircleContact
    model: Model
    options: SolverOptions
    extras: dict = None  # optional items by name: cohesive, selfcontact, damping, ...
    folds: FoldTracker | None = None

    def item(self, name: str):
        """The optional item ``name`` or None."""
        return (self.extras or {}).get(name)


def _prony(scene: Scene) -> dict | None:
    name = scene.material.get("prony")
    if not name:
        return None
    path = Path(name)
    if not path.is_absolute() and scene.source:
        path = Path(scene.source).parent / path
    return read_prony(path)


def build(scene: Scene) -> Built:
    """Mesh, items (substrate, probe contact and the enabled effects) and model."""
    mesh = make_mesh(scene)
    prony = _prony(scene)
    mu = prony["G_inf"] if prony else scene.shear_modulus
    mu0 = mu + (prony["G"].sum() if prony else 0.0)
    element = str(scene.mesh.get("element", "q1p0"))
    kappa = mu0 * float(scene.material.get("bulk_ratio", 5000))
    solid = make_solid(mesh, mu, kappa, element, float(scene.mesh.get("hourglass_scale", 1.0)),
                       hourglass_modulus=mu0)
    path = make_path(scene, int(scene.material.get("hold_increments", 12)) if prony else 1)
    c = scene.contact
    penalty = float(c.get("penalty", 100.0)) * mu / mesh.h_min
    probe = RigidCircleContact(mesh, scene.radius, path, penalty,
                               curvature=c.get("curvature", "converged"))
    items, extras = [solid, probe], {}
    if prony is not None and len(prony["G"]):
        extras["viscoelastic"] = PronyOverstress(solid, prony["G"], prony["tau"])
    ly = scene.layer
    if ly and float(ly.get("thickness", 0)) > 0 and float(ly.get("modulus_ratio", 1)) != 1:
        extras["layer"] = StiffLayer(mesh, mu, float(ly["thickness"]), float(ly["modulus_ratio"]),
                                     element, float(scene.mesh.get("hourglass_scale", 1.0)))
    itf = scene.interface
    if itf:
        extras["cohesive"] = CohesiveInterface(
            probe, float(itf["sigma_max"]), float(itf["delta_f"]),
            float(itf.get("stiffness", 2e11)), bool(itf.get("reversible", False)),
            float(itf.get("viscosity", 0.0)), str(itf.get("tangent", "implex")),
            float(itf.get("implex_tolerance", 0.05)), MixedModeLaw.from_table(itf))
    if scene.selfcontact.get("enabled", bool(itf)):
        eps = float(scene.selfcontact.get("penalty", 100.0)) * mu / mesh.h_min
        extras["selfcontact"] = SelfContact(mesh, eps)
    if scene.damping:
        ld, H = scene.loading, float(scene.geometry["substrate_thickness"])
        coef = float(scene.damping["factor"]) * mu / (float(ld["slide_speed"]) * H)
        extras["damping"] = ViscousDamping(mesh, coef,
                                           float(scene.damping.get("max_scale", 1.0)))
    items += list(extras.values())
    opts = solver_options(scene)
    fixed = fixed_dofs(mesh, scene.boundary)
    cls = CoupledModel if "selfcontact" in extras else Model
    model = cls(items, mesh.n_dofs, fixed, linear_solver=opts.linear_solver,
                ordering=column_ordering(mesh, fixed))
    model.length_scale = mesh.h_min
    folds = None
    if "selfcontact" in extras:
        f = scene.folds
        folds = FoldTracker(extras["selfcontact"], path.position, mesh.h_min,
                            float(f.get("min_size", 0.5e-6)), float(f.get("min_elements", 2)),
                            None if f.get("release_travel") is None
                            else float(f["release_travel"]),
                            float(f.get("slip_drop", 0.25)),
                            float(f.get("match_distance", 3e-6)))
    return Built(scene, mesh, path, solid, probe, model, opts, extras, folds)
