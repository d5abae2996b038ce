"""Typed scene specs: one frozen dataclass per scene table, every default in one place.

A scene (TOML, SI units) is read once, here, into a :class:`SceneSpec`; the rest of
:mod:`fem` reads typed attributes (``spec.mesh.surface_element``) and never a default of
its own. Every key of every table is checked: an unknown key (with the nearest valid
one), a missing required key, a wrong type, a non-finite or out-of-range value, and a
surface element so small that the mesh would exceed ``[mesh] max_dofs`` (estimated
before meshing, :func:`estimate_dofs`) raise a :class:`SceneError` naming the file, the
table and the key.

Tables and keys (``*``: required; the defaults are the dataclass defaults below)::

    [geometry]    radius*, substrate_width*, substrate_thickness*          (m)
    [material]    shear_modulus* (Pa), bulk_ratio, prony, hold_increments
    [loading]     depth*, approach_speed*, hold* (s), slide_speed*, slide_distance*,
                  initial_gap, retract_distance, retract_speed, stop, peak_drop
    [mesh]        surface_element*, growth, max_element, fine_margin, fine_depth, shift,
                  max_dofs
    [boundary]    bottom, sides
    [contact]     penalty (mu / h_min), curvature
    [output]      snapshot_interval (m of probe travel)
    [solver]      the fields of fem.solve.solver.SolverOptions (its defaults)
    [interface]   sigma_max* (Pa), delta_f* (m), stiffness (N/m^3), reversible,
                  viscosity (s), tangent, implex_tolerance          (absent: no adhesion)
    [selfcontact] enabled (default: whether [interface] is given), penalty (mu / h_min)
    [damping]     factor*, max_scale                                (absent: no damping)
    [layer]       thickness* (m), modulus_ratio*                    (absent: no layer)
    [folds]       min_size (m), min_elements, release_travel (m), slip_drop,
                  match_distance (m)

The meaning of each key is documented on its table's class and on the item it feeds
(:mod:`fem.problem.scene`).

Hashing and storing
-------------------
:meth:`SceneSpec.to_dict` returns the *given* tables and keys, each value as written
(validated; an integer stays an integer), which is exactly the mapping a scene was
hashed from before typed specs existed: a stored result keeps its hash. A default
written out explicitly therefore still changes the hash, as it always did.
``to_dict(defaults=True)`` returns every key with its effective value (derived defaults
resolved), for reading what a run used.
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from fem.solve.backends import BACKENDS
from fem.solve.solver import SolverOptions

__all__ = ["BoundarySpec", "ContactSpec", "DampingSpec", "FoldsSpec", "GeometrySpec",
           "InterfaceSpec", "LayerSpec", "LoadingSpec", "MAX_DOFS", "MaterialSpec",
           "MeshSpec", "OutputSpec", "Rule", "SceneError", "SceneSpec", "SelfContactSpec",
           "TABLES", "check_keys", "check_tables", "default", "estimate_dofs", "load_spec",
           "required", "rules"]

#: Default ``[mesh] max_dofs``: a larger mesh is refused before it is built (a scene may
#: raise it). The paper's 0.2 um mesh has 2.7e4 DOFs; the banded Cholesky of 1e6 DOFs
#: needs several GB.
MAX_DOFS = 1_000_000


class SceneError(ValueError):
    """A scene (or pipeline) table that cannot be used.

    Attributes
    ----------
    source : str
        The file (or another description of where the mapping came from).
    table : str
        The table (``"loading"``, ``"scene.solver"``, ...); empty for the whole file.
    key : str
        The key; empty for a whole table.
    """

    def __init__(self, message: str, *, source: str = "", table: str = "", key: str = ""):
        self.source, self.table, self.key, self.reason = str(source), table, key, message
        where = (f"[{table}]" + (f" {key}" if key else "")) if table else key
        text = ": ".join(p for p in (self.source, where, message) if p)
        super().__init__(text)


# -- field rules ----------------------------------------------------------------------

@dataclass(frozen=True)
class Rule:
    """What a key accepts: ``kind`` (``"float"``, ``"int"``, ``"bool"``, ``"str"`` or
    ``"pair"``, two increasing floats) and its range (``gt``, ``ge``, ``lt``, ``le``),
    whether +inf (``inf``) or None (``optional``) is allowed, or the ``choices``."""

    kind: str
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    inf: bool = False  # +inf allowed (e.g. "no limit")
    optional: bool = False  # None allowed (an unset derived default)
    choices: tuple[str, ...] = ()

    def check(self, value: Any) -> Any:
        """The typed value, or ``ValueError`` with the reason."""
        if value is None and self.optional:
            return None
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"must be true or false, not {value!r}")
            return value
        if self.kind == "str":
            if not isinstance(value, str):
                raise ValueError(f"must be a string, not {value!r}")
            if self.choices and value not in self.choices:
                near = difflib.get_close_matches(value, self.choices, n=1)
                raise ValueError(f"must be one of {', '.join(map(repr, self.choices))}, not "
                                 f"{value!r}" + (f" (did you mean {near[0]!r}?)" if near else ""))
            return value
        if self.kind == "pair":
            if not isinstance(value, list | tuple) or len(value) != 2:
                raise ValueError(f"must be a list of two numbers, not {value!r}")
            a, b = (replace(self, kind="float").check(v) for v in value)
            if not a < b:
                raise ValueError(f"must be increasing, not {value!r}")
            return (a, b)
        if isinstance(value, bool) or not isinstance(value, int | float):
            what = "an integer" if self.kind == "int" else "a number"
            raise ValueError(f"must be {what}, not {value!r}")
        if self.kind == "int":
            if not isinstance(value, int):
                raise ValueError(f"must be an integer, not {value!r}")
        else:
            value = float(value)
            if math.isnan(value):
                raise ValueError("must be a number, not nan")
            if math.isinf(value) and not (self.inf and value > 0):
                raise ValueError(f"must be finite, not {value}")
        for bound, ok, text in ((self.gt, lambda b: value > b, ">"),
                                (self.ge, lambda b: value >= b, ">="),
                                (self.lt, lambda b: value < b, "<"),
                                (self.le, lambda b: value <= b, "<=")):
            if bound is not None and not ok(bound):
                raise ValueError(f"must be {text} {bound:g}, not {value!r}")
        return value


def _key(kind: str, default: Any = MISSING, **rule: Any) -> Any:
    """A dataclass field with its rule (no default: required)."""
    return field(default=default, metadata={"rule": Rule(kind, **rule)})


def _num(default: Any = MISSING, **rule: Any) -> Any:
    return _key("float", default, **rule)


# -- the tables -----------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class GeometrySpec:
    """``[geometry]``: probe radius and substrate size, m."""

    radius: float = _num(gt=0)
    substrate_width: float = _num(gt=0)
    substrate_thickness: float = _num(gt=0)


@dataclass(frozen=True, kw_only=True)
class MaterialSpec:
    """``[material]``: neo-Hookean substrate.

    ``shear_modulus`` (Pa); ``bulk_ratio`` kappa / mu; ``prony`` a Prony material file
    (relative to the scene; the substrate then has mu = G_inf of the file) whose hold is
    split into ``hold_increments`` geometrically growing increments.
    """

    shear_modulus: float = _num(gt=0)
    bulk_ratio: float = _num(5000.0, gt=0)
    prony: str | None = _key("str", None, optional=True)
    hold_increments: int = _key("int", 12, ge=1)


@dataclass(frozen=True, kw_only=True)
class LoadingSpec:
    """``[loading]``: approach to ``depth``, hold, slide, optional retraction (m, m/s, s).

    ``retract_speed`` defaults to ``approach_speed``. ``stop``: ``"end"`` runs the whole
    path, ``"release"`` ends at the first fold release, ``"peak"`` also once F_L fell
    ``peak_drop`` below its peak (:class:`fem.post.output.Recorder`).
    """

    depth: float = _num(ge=0)
    approach_speed: float = _num(gt=0)
    hold: float = _num(ge=0)
    slide_speed: float = _num(gt=0)
    slide_distance: float = _num(ge=0)
    initial_gap: float = _num(0.0, ge=0)
    retract_distance: float = _num(0.0, ge=0)
    retract_speed: float | None = _num(None, gt=0, optional=True)
    stop: str = _key("str", "end", choices=("end", "peak", "release"))
    peak_drop: float = _num(0.25, gt=0, lt=1)


@dataclass(frozen=True, kw_only=True)
class MeshSpec:
    """``[mesh]``: the graded substrate mesh (m).

    Square ``surface_element`` edges in a band ``fine_margin`` beyond the contact and
    the slide, ``fine_depth`` deep (default depth + 1 um), growing by ``growth`` up to
    ``max_element`` (default thickness / 12) outside it; ``shift`` moves the band and
    its grid lines along x. A mesh estimated above ``max_dofs`` DOFs is refused.
    ``element``: the substrate element (:data:`fem.physics.solid.ELEMENTS`: ``q1p0`` mean
    dilatation, or ``q1p0r`` the 1-point hybrid with hourglass control, the CPE4RH
    analogue, whose bending-exact hourglass stiffness is multiplied by ``hourglass_scale``).
    """

    surface_element: float = _num(gt=0)
    growth: float = _num(1.15, ge=1, le=10)
    max_element: float | None = _num(None, gt=0, optional=True)
    fine_margin: float = _num(4e-6, ge=0)
    fine_depth: float | None = _num(None, gt=0, optional=True)
    shift: float = _num(0.0)
    max_dofs: int = _key("int", MAX_DOFS, ge=1)
    element: str = _key("str", "q1p0", choices=("q1p0", "q1p0r"))
    hourglass_scale: float = _num(1.0, gt=0)


@dataclass(frozen=True, kw_only=True)
class BoundarySpec:
    """``[boundary]``: the bottom (fixed or roller) and the sides (roller, fixed, free)."""

    bottom: str = _key("str", "fixed", choices=("fixed", "roller"))
    sides: str = _key("str", "roller", choices=("roller", "fixed", "free"))


@dataclass(frozen=True, kw_only=True)
class ContactSpec:
    """``[contact]``: probe penalty in units of mu / h_min; gaps of the curvature term."""

    penalty: float = _num(100.0, gt=0)
    curvature: str = _key("str", "converged", choices=("converged", "trial"))


@dataclass(frozen=True, kw_only=True)
class OutputSpec:
    """``[output]``: probe travel between slide snapshots, m."""

    snapshot_interval: float = _num(1e-6, gt=0)


@dataclass(frozen=True, kw_only=True)
class InterfaceSpec:
    """``[interface]``: the bilinear cohesive law (:class:`fem.physics.cohesive.CohesiveInterface`).

    ``sigma_max`` Pa, ``delta_f`` m, ``stiffness`` N/m^3 (sigma_max / stiffness must be
    below delta_f), ``viscosity`` s. The mixed-mode choices the paper leaves open
    (:class:`fem.physics.cohesive.MixedModeLaw`; the defaults are the law of the paper scenes):
    shear-to-normal strength and stiffness ratios, ``initiation`` (max stress or
    quadratic), ``evolution`` (displacement, or Benzeggagh-Kenane with ``bk_exponent`` and
    ``shear_fracture_ratio`` G_IIc / G_Ic), the effective ``separation`` and whether damage
    grows under normal compression.
    """

    sigma_max: float = _num(gt=0)
    delta_f: float = _num(gt=0)
    stiffness: float = _num(2e11, gt=0)
    reversible: bool = _key("bool", False)
    viscosity: float = _num(0.0, ge=0)
    tangent: str = _key("str", "implex", choices=("implex", "consistent", "secant"))
    implex_tolerance: float = _num(0.05, gt=0)
    shear_strength_ratio: float = _num(1.0, gt=0)
    shear_stiffness_ratio: float = _num(1.0, gt=0)
    initiation: str = _key("str", "max_stress", choices=("max_stress", "quadratic"))
    evolution: str = _key("str", "displacement", choices=("displacement", "bk"))
    bk_exponent: float = _num(2.0, gt=0)
    shear_fracture_ratio: float = _num(1.0, gt=0)
    separation: str = _key("str", "euclidean", choices=("euclidean", "weighted"))
    compression_damage: bool = _key("bool", True)


@dataclass(frozen=True, kw_only=True)
class SelfContactSpec:
    """``[selfcontact]``: on by default with an interface; penalty in mu / h_min."""

    enabled: bool | None = _key("bool", None, optional=True)
    penalty: float = _num(100.0, gt=0)


@dataclass(frozen=True, kw_only=True)
class DampingSpec:
    """``[damping]``: c = factor mu / (slide_speed H); adaptive up to ``max_scale``."""

    factor: float = _num(ge=0)
    max_scale: float = _num(1.0, ge=1)


@dataclass(frozen=True, kw_only=True)
class LayerSpec:
    """``[layer]``: a stiff surface layer, m; modulus over the substrate's."""

    thickness: float = _num(ge=0)
    modulus_ratio: float = _num(gt=0)


@dataclass(frozen=True, kw_only=True)
class FoldsSpec:
    """``[folds]``: fold detection (:class:`fem.physics.folds.FoldTracker`), lengths in m.

    ``release_travel`` defaults to the size threshold.
    """

    min_size: float = _num(0.5e-6, gt=0)
    min_elements: float = _num(2.0, ge=0)
    release_travel: float | None = _num(None, gt=0, optional=True)
    slip_drop: float = _num(0.25, gt=0, le=1)
    match_distance: float = _num(3e-6, gt=0)


#: Rules of ``[solver]`` (the defaults are :class:`fem.solve.solver.SolverOptions`'s).
_SOLVER_RULES: dict[str, Rule] = {
    "initial_increment": Rule("float", gt=0), "max_increment": Rule("float", gt=0),
    "min_increment": Rule("float", gt=0), "rtol": Rule("float", gt=0),
    "force_floor": Rule("float", ge=0), "utol": Rule("float", ge=0),
    "max_iterations": Rule("int", ge=1), "easy_iterations": Rule("int", ge=0),
    "growth": Rule("float", ge=1), "cutback": Rule("float", gt=0, lt=1),
    "line_search": Rule("bool"), "full_step_growth": Rule("float", gt=0, inf=True),
    "max_backtracks": Rule("int", ge=0),
    "predictor": Rule("str", choices=("tangent", "extrapolate", "none")),
    "linear_solver": Rule("str", choices=BACKENDS), "linear_threads": Rule("int", ge=1),
    "max_corrections": Rule("int", ge=0), "freeze_after": Rule("int", ge=0),
    "diverge_factor": Rule("float", gt=0, inf=True), "diverge_after": Rule("int", ge=3),
    "stall_after": Rule("int", ge=0),
    "stall_factor": Rule("float", gt=0), "stall_window": Rule("int", ge=1),
    "stall_band": Rule("pair", gt=0), "cycle_after": Rule("int", ge=0),
    "cycle_window": Rule("int", ge=1), "cycle_tol": Rule("float", gt=0),
    "adapt_below": Rule("float", ge=0), "max_wall_time": Rule("float", gt=0, inf=True),
    "relax_below": Rule("float", ge=0), "relax_iterations": Rule("int", ge=1),
    "relax_shift": Rule("float", gt=0), "relax_max_shift": Rule("float", gt=0),
    "relax_raise": Rule("float", gt=1), "relax_newton": Rule("float", gt=0),
    "indefinite": Rule("str", choices=("lu", "shift")),
    "step_control": Rule("str", choices=("iterations", "error")),
}

#: Every scene table and its class.
TABLES: dict[str, type] = {
    "geometry": GeometrySpec, "material": MaterialSpec, "loading": LoadingSpec,
    "mesh": MeshSpec, "boundary": BoundarySpec, "contact": ContactSpec,
    "output": OutputSpec, "solver": SolverOptions, "interface": InterfaceSpec,
    "selfcontact": SelfContactSpec, "damping": DampingSpec, "layer": LayerSpec,
    "folds": FoldsSpec,
}
#: Tables whose absence turns their item off.
_OPTIONAL = ("interface", "damping", "layer")


def _rules(cls: type) -> dict[str, Rule]:
    if cls is SolverOptions:
        return _SOLVER_RULES
    return {f.name: f.metadata["rule"] for f in fields(cls)}


def rules(table: str) -> dict[str, Rule]:
    """The keys of scene table ``table`` and what each accepts."""
    return dict(_rules(TABLES[table]))


def required(table: str) -> list[str]:
    """The required keys of scene table ``table``."""
    return _required(TABLES[table])


def _required(cls: type) -> list[str]:
    return [f.name for f in fields(cls)
            if f.default is MISSING and f.default_factory is MISSING]


def default(table: str, key: str) -> Any:
    """The default of ``[table] key`` (``MISSING`` for a required key)."""
    f = next(f for f in fields(TABLES[table]) if f.name == key)
    return f.default


def _unknown(key: str, valid: list[str], *, source: str, table: str) -> SceneError:
    near = difflib.get_close_matches(key, valid, n=1, cutoff=0.5)
    hint = f"did you mean {near[0]!r}? " if near else ""
    what = "unknown table" if not table else "unknown key"
    return SceneError(f"{what} {key!r}; {hint}valid: {', '.join(valid)}",
                      source=source, table=table, key=key)


def check_keys(values: Any, rules: Mapping[str, Rule], *, source: str, table: str,
               required: tuple[str, ...] | list[str] = ()) -> dict[str, Any]:
    """Typed values of the keys of one table, each checked by its rule.

    Raises
    ------
    SceneError
        Not a table, an unknown key (with the nearest valid one), a missing required key,
        or a value its rule refuses; naming ``source``, ``table`` and the key.
    """
    if not isinstance(values, Mapping):
        raise SceneError(f"must be a table of keys, not {values!r}", source=source,
                         table=table)
    out = {}
    for key, value in values.items():
        if key not in rules:
            raise _unknown(str(key), list(rules), source=source, table=table)
        try:
            out[key] = rules[key].check(value)
        except ValueError as exc:
            raise SceneError(str(exc), source=source, table=table, key=key) from None
    missing = [k for k in required if k not in values]
    if missing:
        raise SceneError(f"missing required key{'s' if len(missing) > 1 else ''} "
                         f"{', '.join(missing)}", source=source, table=table, key=missing[0])
    return out


def _check_table(name: str, values: Any, *, source: str, label: str | None = None,
                 partial: bool = False) -> dict[str, Any]:
    """Typed values of the keys given in one scene table (raises :class:`SceneError`)."""
    cls = TABLES[name]
    return check_keys(values, _rules(cls), source=source, table=label or name,
                      required=() if partial else _required(cls))


def check_tables(d: Mapping, *, source: str = "", prefix: str = "") -> None:
    """Check a partial scene (e.g. a pipeline's ``[scene]``, merged into full scenes
    later): table names, key names, types and ranges; required keys are not asked for.

    Raises
    ------
    SceneError
        Naming ``source``, the table (``prefix`` + name) and the key.
    """
    if not isinstance(d, Mapping):
        raise SceneError(f"must be a table of fem tables, not {d!r}", source=source,
                         table=prefix.rstrip("."))
    for name, values in d.items():
        if name not in TABLES:
            raise _unknown(str(name), list(TABLES), source=source,
                           table=prefix.rstrip("."))
        _check_table(name, values, source=source, label=prefix + name, partial=True)


# -- the mesh size before meshing -----------------------------------------------------

def _lines_at_least(lo: float, hi: float, fine_lo: float, fine_hi: float, h: float,
                    h_max: float) -> float:
    """A lower bound of the grid lines of :func:`fem.core.mesh.graded_axis`: the band in
    elements of ``h`` (rounded: within h / 2), the rest in elements no longer than
    ``max(1.5 h, h_max)``."""
    fine_lo, fine_hi = max(lo, fine_lo), min(hi, fine_hi)
    band = max(fine_hi - fine_lo, 0.0)
    return band / h + max(hi - lo - band - h, 0.0) / max(1.5 * h, h_max)


def _lines_at_most(lo: float, hi: float, fine_lo: float, fine_hi: float, h: float,
                   h_max: float) -> float:
    """An upper bound of the grid lines of :func:`fem.core.mesh.graded_axis` (but for one per
    side, no element is shorter than ``min(h, h_max) / 2``; the band's rounding moves
    its ends by at most h / 2)."""
    fine_lo, fine_hi = max(lo, fine_lo), min(hi, fine_hi)
    band = max(fine_hi - fine_lo, 0.0)
    return 4 + band / h + 2 * (hi - lo - band + h) / min(h, h_max)


def _bands(spec: SceneSpec) -> tuple[tuple, tuple]:
    """(lo, hi, fine_lo, fine_hi) along x and y, as :func:`fem.problem.scene.make_mesh` sets
    them."""
    g, ld, m = spec.geometry, spec.loading, spec.mesh
    R, d = g.radius, ld.depth
    half = math.sqrt(max(d * (2 * R - d), 0.0))
    W, H = g.substrate_width, g.substrate_thickness
    x = (-W / 2, W / 2, -half - m.fine_margin + m.shift,
         ld.slide_distance + half + m.fine_margin + m.shift)
    return x, (-H, 0.0, -m.fine_depth, 0.0)


def estimate_dofs(spec: SceneSpec) -> int:
    """DOFs of the scene's mesh, counted before it is built.

    The grid lines of each axis come from :func:`fem.core.mesh.graded_axis` (one dimension:
    cheap) once a lower bound of the count is within ``[mesh] max_dofs``; above it the
    lower bound is returned (the mesh is refused either way), so a tiny surface
    element never allocates its grid.
    """
    from fem.core.mesh import graded_axis

    m = spec.mesh
    x, y = _bands(spec)
    h, q, h_max = m.surface_element, m.growth, m.max_element
    bound = 2 * _lines_at_least(*x, h, h_max) * _lines_at_least(*y, h, h_max)
    if bound > m.max_dofs:
        return int(min(bound, 1e300))
    return 2 * len(graded_axis(*x, h, q, h_max)) * len(graded_axis(*y, h, q, h_max))


# -- the scene ------------------------------------------------------------------------

@dataclass(frozen=True)
class SceneSpec:
    """A validated scene: one typed table each (SI units); build with :meth:`from_dict`.

    Optional physics tables (``interface``, ``damping``, ``layer``) are None when absent.
    Derived defaults (``mesh.max_element``, ``mesh.fine_depth``,
    ``loading.retract_speed``, ``selfcontact.enabled``) are resolved.
    """

    geometry: GeometrySpec
    material: MaterialSpec
    loading: LoadingSpec
    mesh: MeshSpec
    boundary: BoundarySpec = BoundarySpec()
    contact: ContactSpec = ContactSpec()
    output: OutputSpec = OutputSpec()
    solver: SolverOptions = SolverOptions()
    interface: InterfaceSpec | None = None
    selfcontact: SelfContactSpec = SelfContactSpec()
    damping: DampingSpec | None = None
    layer: LayerSpec | None = None
    folds: FoldsSpec = FoldsSpec()
    source: str = ""
    #: the given tables and keys as written (what :meth:`to_dict` returns)
    given: dict = field(default_factory=dict, repr=False, compare=False, hash=False)

    @classmethod
    def from_dict(cls, d: Mapping, source: str | Path = "") -> SceneSpec:
        """Validate a scene mapping (TOML tables as dicts).

        Raises
        ------
        SceneError
            An unknown table or key, a missing required key, a wrong type, a non-finite
            or out-of-range value, or a mesh above ``[mesh] max_dofs``; the message names
            ``source``, the table and the key.
        """
        source = str(source)
        if not isinstance(d, Mapping):
            raise SceneError(f"a scene must be a mapping of tables, not {type(d).__name__}",
                             source=source)
        for name in d:
            if name not in TABLES:
                raise _unknown(str(name), list(TABLES), source=source, table="")
        for name in ("geometry", "material", "loading", "mesh"):
            if name not in d:
                missing = ", ".join(_required(TABLES[name]))
                raise SceneError(f"missing table (needs {missing})", source=source,
                                 table=name)
        typed = {name: _check_table(name, values, source=source)
                 for name, values in d.items()}
        tables = {}
        for name, cls_ in TABLES.items():
            if name in _OPTIONAL and name not in typed:
                tables[name] = None
                continue
            try:
                tables[name] = cls_(**typed.get(name, {}))
            except ValueError as exc:  # SolverOptions' own checks
                raise SceneError(str(exc), source=source, table=name) from None
        g, ld, m = tables["geometry"], tables["loading"], tables["mesh"]
        tables["mesh"] = replace(
            m, max_element=g.substrate_thickness / 12 if m.max_element is None
            else m.max_element,
            fine_depth=ld.depth + 1e-6 if m.fine_depth is None else m.fine_depth)
        if ld.retract_speed is None:
            tables["loading"] = replace(ld, retract_speed=ld.approach_speed)
        sc = tables["selfcontact"]
        if sc.enabled is None:
            tables["selfcontact"] = replace(sc, enabled=tables["interface"] is not None)
        spec = cls(**tables, source=source, given=_plain(d))
        spec._check_consistent()
        return spec

    def _check_consistent(self) -> None:
        """Checks between keys (ranges that depend on other keys, the mesh size)."""
        src = self.source
        g, ld, m = self.geometry, self.loading, self.mesh
        if ld.depth > g.radius:
            raise SceneError(f"must be at most the probe radius {g.radius:g} m, not "
                             f"{ld.depth:g}", source=src, table="loading", key="depth")
        if ld.depth >= g.substrate_thickness:
            raise SceneError(f"must be below the substrate thickness "
                             f"{g.substrate_thickness:g} m, not {ld.depth:g}",
                             source=src, table="loading", key="depth")
        if m.surface_element > min(g.substrate_thickness, g.substrate_width):
            raise SceneError(f"must be at most the substrate size, not "
                             f"{m.surface_element:g} m", source=src, table="mesh",
                             key="surface_element")
        itf = self.interface
        if itf is not None and itf.sigma_max / itf.stiffness >= itf.delta_f:
            raise SceneError(f"must exceed sigma_max / stiffness = "
                             f"{itf.sigma_max / itf.stiffness:g} m (the separation at the "
                             f"strength), not {itf.delta_f:g}", source=src,
                             table="interface", key="delta_f")
        s = self.solver
        if s.min_increment > s.max_increment:
            raise SceneError(f"must not exceed max_increment = {s.max_increment:g} s, not "
                             f"{s.min_increment:g}", source=src, table="solver",
                             key="min_increment")
        x, y = _bands(self)
        h, h_max = m.surface_element, m.max_element
        at_most = 2 * _lines_at_most(*x, h, h_max) * _lines_at_most(*y, h, h_max)
        n = 0 if at_most <= m.max_dofs else estimate_dofs(self)  # count only when close
        if n > m.max_dofs:
            raise SceneError(
                f"{m.surface_element:g} m would make a mesh of about "
                f"{n:.3g} DOFs, above max_dofs = {m.max_dofs} (use a coarser surface element "
                f"or raise [mesh] max_dofs)", source=src, table="mesh",
                key="surface_element")

    def to_dict(self, *, defaults: bool = False) -> dict:
        """The scene as TOML tables.

        Parameters
        ----------
        defaults : bool
            False (the canonical form, hashed and stored): the given tables and keys as
            written. True: every table and key with its effective value.
        """
        if not defaults:
            return copy.deepcopy(self.given)
        out = {}
        for name in TABLES:
            table = getattr(self, name)
            if table is not None:
                out[name] = {f.name: (list(v) if isinstance(v := getattr(table, f.name),
                                                             tuple) else v)
                             for f in fields(table)}
        return out

    def updated(self, changes: Mapping) -> SceneSpec:
        """A new spec with the keys of ``changes`` (tables of keys) set, validated again
        (derived defaults follow the new values)."""
        d = self.to_dict()
        for name, values in changes.items():
            if not isinstance(values, Mapping):
                raise SceneError(f"must be a table of keys, not {values!r}",
                                 source=self.source, table=str(name))
            d[name] = {**d.get(name, {}), **values}
        return SceneSpec.from_dict(d, source=self.source)

    @property
    def radius(self) -> float:
        """Probe radius, m."""
        return self.geometry.radius

    @property
    def shear_modulus(self) -> float:
        """Shear modulus of ``[material]``, Pa."""
        return self.material.shear_modulus


def _plain(d: Mapping) -> dict:
    """A deep copy of nested mappings as plain dicts."""
    return {k: _plain(v) if isinstance(v, Mapping) else copy.deepcopy(v) for k, v in d.items()}


def load_spec(path: str | Path) -> SceneSpec:
    """Read and validate a TOML scene file.

    Raises
    ------
    SceneError
        The file is not valid TOML, or a table or key is invalid (see
        :meth:`SceneSpec.from_dict`).
    OSError
        The file cannot be read.
    """
    with open(path, "rb") as fh:
        try:
            d = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise SceneError(f"not valid TOML ({exc})", source=str(path)) from None
    return SceneSpec.from_dict(d, source=str(path))
