"""Scene files (TOML, SI units) and the model they describe.

A scene is read and validated once into a :class:`fem.problem.spec.SceneSpec` (``Scene`` here):
one frozen dataclass per table, with every key, default and allowed range in
:mod:`fem.problem.spec`. This module turns it into a model:

- ``[geometry]``, ``[material]``, ``[mesh]`` -> the graded substrate mesh and the
  neo-Hookean solid (``[material] prony``: a Prony material file, relative to the
  scene; mu = G_inf of the file, the hold split into ``hold_increments``)
- ``[loading]`` -> the probe path (approach, hold, slide, retraction)
- ``[boundary]`` -> the constrained DOFs; ``[contact]`` -> the rigid probe
- ``[solver]`` -> :class:`fem.solve.solver.SolverOptions`; ``[output]`` -> the recorder

Physics tables (each maps to one item; a table that is absent costs nothing)::

    [interface]   -> fem.physics.cohesive      [selfcontact] -> fem.physics.selfcontact
    [damping]     -> fem.physics.damping       [layer]       -> fem.physics.layer
    [folds]       -> fem.physics.folds (the tracker, with self-contact)
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from fem.core.mesh import Mesh, substrate_mesh
from fem.core.path import Phase, ProbePath, indent_hold_slide
from fem.physics.cohesive import CohesiveInterface, MixedModeLaw
from fem.physics.contact import RigidCircleContact
from fem.physics.damping import ViscousDamping
from fem.physics.folds import FoldTracker
from fem.physics.layer import StiffLayer
from fem.physics.selfcontact import SelfContact
from fem.physics.solid import NearlyIncompressibleSolid, make_solid
from fem.physics.viscoelastic import PronyOverstress, read_prony
from fem.problem.spec import BoundarySpec, SceneSpec, load_spec
from fem.solve.backends import solver_factory
from fem.solve.lowrank import CoupledModel
from fem.solve.solver import Model, SolverOptions

__all__ = ["Built", "Scene", "build", "column_ordering", "fixed_dofs", "load_scene"]

#: A validated scene (the typed tables of :mod:`fem.problem.spec`).
Scene = SceneSpec


def load_scene(path: str | Path) -> Scene:
    """Read and validate a TOML scene file (raises :class:`fem.problem.spec.SceneError`)."""
    return load_spec(path)


def make_mesh(scene: Scene) -> Mesh:
    """The graded substrate mesh of a scene."""
    g, ld, m = scene.geometry, scene.loading, scene.mesh
    R, d = g.radius, ld.depth
    half = np.sqrt(max(d * (2 * R - d), 0.0))  # geometric contact half-width
    margin, shift = m.fine_margin, m.shift
    fine_x = (-half - margin + shift, ld.slide_distance + half + margin + shift)
    return substrate_mesh(g.substrate_width, g.substrate_thickness, m.surface_element, fine_x,
                          m.fine_depth, m.growth, m.max_element)


def fixed_dofs(mesh: Mesh, boundary: BoundarySpec) -> np.ndarray:
    """Constrained DOFs for ``bottom`` (fixed/roller) and ``sides`` (roller/fixed/free)."""
    bottom, sides = boundary.bottom, boundary.sides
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
    path = indent_hold_slide(scene.radius, ld.depth, ld.approach_speed, ld.hold, ld.slide_speed,
                             ld.slide_distance, ld.initial_gap, ld.retract_distance,
                             ld.retract_speed)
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
    """Solver controls of the scene (``[solver]``)."""
    return scene.solver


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
    name = scene.material.prony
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
    element, hg = scene.mesh.element, scene.mesh.hourglass_scale
    solid = make_solid(mesh, mu, mu0 * scene.material.bulk_ratio, element, hg,
                       hourglass_modulus=mu0)
    path = make_path(scene, scene.material.hold_increments if prony else 1)
    c = scene.contact
    probe = RigidCircleContact(mesh, scene.radius, path, c.penalty * mu / mesh.h_min,
                               curvature=c.curvature)
    items, extras = [solid, probe], {}
    if prony is not None and len(prony["G"]):
        extras["viscoelastic"] = PronyOverstress(solid, prony["G"], prony["tau"])
    ly = scene.layer
    if ly is not None and ly.thickness > 0 and ly.modulus_ratio != 1:
        extras["layer"] = StiffLayer(mesh, mu, ly.thickness, ly.modulus_ratio, element, hg)
    itf = scene.interface
    if itf is not None:
        extras["cohesive"] = CohesiveInterface(
            probe, itf.sigma_max, itf.delta_f, itf.stiffness, itf.reversible, itf.viscosity,
            itf.tangent, itf.implex_tolerance,
            MixedModeLaw(**{f.name: getattr(itf, f.name) for f in fields(MixedModeLaw)}))
    if scene.selfcontact.enabled:
        extras["selfcontact"] = SelfContact(mesh, scene.selfcontact.penalty * mu / mesh.h_min)
    if scene.damping is not None:
        coef = scene.damping.factor * mu / (scene.loading.slide_speed
                                            * scene.geometry.substrate_thickness)
        extras["damping"] = ViscousDamping(mesh, coef, scene.damping.max_scale)
    items += list(extras.values())
    opts = solver_options(scene)
    fixed = fixed_dofs(mesh, scene.boundary)
    cls = CoupledModel if "selfcontact" in extras else Model
    model = cls(items, mesh.n_dofs, fixed,
                linear_solver=solver_factory(opts.linear_solver, opts.linear_threads),
                ordering=column_ordering(mesh, fixed))
    model.length_scale = mesh.h_min
    folds = None
    if "selfcontact" in extras:
        f = scene.folds
        folds = FoldTracker(extras["selfcontact"], path.position, mesh.h_min, f.min_size,
                            f.min_elements, f.release_travel, f.slip_drop, f.match_distance)
    return Built(scene, mesh, path, solid, probe, model, opts, extras, folds)
