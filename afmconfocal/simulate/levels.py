"""Accuracy levels: what each costs and how far it is from a converged reference.

Every level's definition (surface element size, Newton tolerance), what it can resolve
(``classifies_folds``) and its measured errors against the reference set live in one
versioned file, ``levels.json`` beside this module, written by
``python benchmarks/bench_levels.py table --json afmconfocal/simulate/levels.json`` from the
runs of ``bench_levels.py run`` (see ``docs/notes/levels.md``). It is read on first use.

Errors are fractions of the reference value (``F_peak``, ``x_peak``) or metres
(``fold_size_m``), the worst single run (every mesh shift) against the median of the
reference ensemble over the reference scenes; ``None``: not measured. A level that does not
classify folds gives no fold outcome: reports show "not resolved at this level".

:func:`choose_level` implements ``level = "auto"``: the cheapest level (by measured cost,
an ensemble level's counted per run) whose measured errors meet a tolerance such as
``{"F_peak": 0.05, "fold_outcome": True}``, on the reference set and on the check scenes
outside it (``checked``).
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

from fem.problem.spec import Rule, SceneError, check_keys

__all__ = ["Level", "LevelChoice", "LEVELS_FILE", "SCHEMA", "TOLERANCE_RULES", "levels",
           "level", "choose_level", "check_tolerance", "resolves_folds", "NOT_RESOLVED",
           "LevelTable"]

#: The versioned data file of the levels.
LEVELS_FILE = Path(__file__).with_name("levels.json")
SCHEMA = "afmconfocal.levels/1"
#: What a report shows instead of a fold outcome a level cannot give.
NOT_RESOLVED = "not resolved at this level"

#: Keys of a ``tolerance`` table: relative errors of F_peak and x_peak, the fold size's
#: error (m), and whether the fold outcome must be classified.
TOLERANCE_RULES: dict[str, Rule] = {
    "F_peak": Rule("float", gt=0), "x_peak": Rule("float", gt=0),
    "fold_size": Rule("float", gt=0), "fold_outcome": Rule("bool"),
}
#: tolerance key → key of a level's ``errors``
_ERROR_KEY = {"F_peak": "F_peak", "x_peak": "x_peak", "fold_size": "fold_size_m"}


@dataclass(frozen=True)
class Level:
    """One accuracy level.

    Attributes
    ----------
    name : str
        The name scenes and pipelines use.
    surface_element_m : float
        Surface element size, m (the cost order: coarser is cheaper).
    rtol : float
        Newton tolerance (relative residual).
    classifies_folds : bool
        Whether its fold outcome (a fold at or before F_peak) agreed with the reference on
        every reference scene whose ensemble is unanimous.
    guarantee : str
        What it guarantees, in words.
    errors : mapping
        ``F_peak``, ``x_peak`` (fractions) and ``fold_size_m`` (m); None: not measured.
    spread : mapping
        Spread over mesh shifts at this level (half the range over the median;
        ``fold_size_m`` in m).
    cost : mapping
        Median over the reference scenes of ``wall_time_s`` (on a shared machine: an
        upper bound), ``dofs`` and ``newton_iterations``.
    evidence : str
        ``"measured"`` (this level's runs are in the reference set), ``"cited"`` (from
        docs/benchmarks.md) or ``"not measured"``.
    checked : mapping
        How its claims held on the check scenes outside the reference set: ``scenes``,
        ``passed``, the largest ``F_peak_max`` / ``x_peak_max`` errors there (fractions)
        and ``fold_disagrees``; empty where not checked.
    mesh_shifts : tuple of float
        An ensemble level: its scenes are run once per mesh shift (fractions of an
        element) and stated by the median (:mod:`afmconfocal.simulate.ensemble`); empty
        for a single run. ``cost["runs"]`` says how many runs it takes.
    """

    name: str
    surface_element_m: float
    rtol: float
    classifies_folds: bool
    guarantee: str = ""
    errors: Mapping[str, float | None] = field(default_factory=dict)
    spread: Mapping[str, float | None] = field(default_factory=dict)
    cost: Mapping[str, float | None] = field(default_factory=dict)
    evidence: str = "not measured"
    note: str = ""
    checked: Mapping[str, float] = field(default_factory=dict)
    mesh_shifts: tuple[float, ...] = ()

    def settings(self) -> dict:
        """The scene settings (``surface_element`` m, ``rtol``; an ensemble level's
        ``mesh_shifts`` in elements)."""
        out: dict = {"surface_element": self.surface_element_m, "rtol": self.rtol}
        if self.mesh_shifts:
            out["mesh_shifts"] = list(self.mesh_shifts)
        return out

    @property
    def runs(self) -> int:
        """Runs per scene (1, or one per mesh shift of an ensemble level)."""
        return max(1, len(self.mesh_shifts))

    @property
    def work(self) -> float | None:
        """Machine-independent cost per scene: DOFs × Newton iterations × runs (None where
        the cost was not measured)."""
        d, n = self.cost.get("dofs"), self.cost.get("newton_iterations")
        return None if d is None or n is None else float(d) * float(n) * self.runs


@dataclass(frozen=True)
class LevelChoice:
    """What ``level = "auto"`` picked, and why (:func:`choose_level`)."""

    level: str
    reason: str
    tolerance: Mapping[str, float | bool]


def _level(name: str, d: Mapping, source: str) -> Level:
    try:
        return Level(name=name, surface_element_m=float(d["surface_element_m"]),
                     rtol=float(d["rtol"]), classifies_folds=bool(d["classifies_folds"]),
                     guarantee=str(d.get("guarantee", "")), errors=dict(d.get("errors", {})),
                     spread=dict(d.get("spread", {})), cost=dict(d.get("cost", {})),
                     evidence=str(d.get("evidence", "not measured")),
                     note=str(d.get("note", "")), checked=dict(d.get("checked", {})),
                     mesh_shifts=tuple(float(x) for x in d.get("mesh_shifts", ())))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{source}: level {name!r}: {exc!r}") from None


@cache
def _load(path: str) -> tuple[dict[str, Level], dict]:
    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{p}: cannot read the levels file ({exc})") from None
    if d.get("schema") != SCHEMA:
        raise ValueError(f"{p}: schema {d.get('schema')!r}, expected {SCHEMA!r}")
    out = {name: _level(name, v, str(p)) for name, v in d["levels"].items()}
    return _cheapest_first(out), d


def _cheapest_first(table: Mapping[str, Level]) -> dict[str, Level]:
    """``table`` ordered by cost: by :attr:`Level.work` where every level has it, else by
    mesh (coarser first; at one mesh, fewer runs first)."""
    if all(lev.work is not None for lev in table.values()):
        return dict(sorted(table.items(), key=lambda kv: kv[1].work))
    return dict(sorted(table.items(), key=lambda kv: (-kv[1].surface_element_m, kv[1].runs)))


def levels(path: str | Path | None = None) -> dict[str, Level]:
    """The levels, cheapest first, from ``levels.json`` (or ``path``)."""
    return dict(_load(str(path or LEVELS_FILE))[0])


def level_data(path: str | Path | None = None) -> dict:
    """The whole levels file (reference set, checks, provenance), as read."""
    return _load(str(path or LEVELS_FILE))[1]


def level(name: str) -> Level:
    """One level by name (ValueError naming the valid ones)."""
    lv = levels()
    if name not in lv:
        raise ValueError(f"unknown accuracy level {name!r}; choose from "
                         f"{', '.join(lv)} or 'auto'")
    return lv[name]


class LevelTable(Mapping):
    """``name → {"surface_element": m, "rtol": ...}`` of every level, read on first use
    (the mapping :data:`afmconfocal.simulate.scenes.LEVELS` is)."""

    def _d(self) -> dict[str, dict]:
        return {k: v.settings() for k, v in levels().items()}

    def __getitem__(self, key: str) -> dict:
        return self._d()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._d())

    def __len__(self) -> int:
        return len(self._d())

    def __repr__(self) -> str:
        return f"LevelTable({self._d()!r})"


def check_tolerance(tolerance, *, source: str = "tolerance", table: str = "tolerance"
                    ) -> dict[str, float | bool]:
    """The typed tolerance table (raises :class:`SceneError` naming the key)."""
    tol = check_keys(tolerance, TOLERANCE_RULES, source=source, table=table)
    if not tol:
        raise SceneError("must give at least one of " + ", ".join(TOLERANCE_RULES),
                         source=source, table=table)
    return tol


def _fmt(key: str, value: float) -> str:
    return f"{value * 1e6:.2g} µm" if key == "fold_size" else f"{100 * value:.3g} %"


def _misses(lv: Level, tol: Mapping) -> list[str]:
    """Why ``lv`` does not meet ``tol`` (empty: it does)."""
    out = []
    for key, want in tol.items():
        if key == "fold_outcome":
            if want and not lv.classifies_folds:
                out.append("fold_outcome: does not classify folds")
            continue
        got, seen = lv.errors.get(_ERROR_KEY[key]), _seen(lv, key)
        if got is None:
            out.append(f"{key}: not measured")
        elif got > want:
            out.append(f"{key} {_fmt(key, got)} > {_fmt(key, want)}")
        elif seen is not None and seen > want:
            out.append(f"{key} {_fmt(key, seen)} > {_fmt(key, want)} on the check scenes")
    return out


def _seen(lev: Level, key: str) -> float | None:
    """A level's largest error for tolerance ``key`` on the check scenes (None: not
    checked, or a key the check scenes do not measure)."""
    return lev.checked.get(f"{key}_max") if key in ("F_peak", "x_peak") else None


def _worst(lev: Level, key: str) -> float:
    """A level's largest measured error for tolerance ``key``: its claim, or its error on
    the check scenes where that was larger."""
    seen = _seen(lev, key)
    return max(lev.errors[_ERROR_KEY[key]], seen if seen is not None else 0.0)


def _checked(lev: Level) -> str:
    """How ``lev``'s claims held outside the reference set, as a clause ('' unchecked)."""
    c = lev.checked
    if not c or not c.get("scenes"):
        return ""
    out = (f"; outside the reference set its claims held on {c['passed']:g} of "
           f"{c['scenes']:g} check scenes")
    if c["passed"] < c["scenes"]:
        out += (f" (F_peak off by up to {100 * c['F_peak_max']:.3g} % there"
                + (f", fold outcome differed on {c['fold_disagrees']:g}"
                   if c.get("fold_disagrees") else "") + ")")
    return out


def choose_level(tolerance, *, table: Mapping[str, Level] | None = None,
                 source: str = "tolerance") -> LevelChoice:
    """The cheapest level whose measured errors meet ``tolerance`` (``level = "auto"``):
    its claimed errors (the worst run on the reference set) and, where it was checked, its
    errors on the check scenes outside the reference set (``Level.checked``), so that a
    level whose claim did not carry over to other scenes is not taken for a tolerance it
    missed there.

    Parameters
    ----------
    tolerance : mapping
        ``F_peak`` / ``x_peak`` (largest relative error), ``fold_size`` (largest error, m),
        ``fold_outcome`` (true: the level must classify folds).
    table : mapping, optional
        Levels to choose from (default: :func:`levels`); cheapest first by measured
        cost (:attr:`Level.work`), else coarsest mesh.

    Raises
    ------
    fem.problem.spec.SceneError
        A bad tolerance key or value, or a tolerance no level meets (naming the key and
        the best any level achieves).
    """
    tol = check_tolerance(tolerance, source=source)
    lv = _cheapest_first(table if table is not None else levels())
    rejected = []
    for name, lev in lv.items():
        miss = _misses(lev, tol)
        if not miss:
            got = ", ".join(f"{k} {_fmt(k, lev.errors[_ERROR_KEY[k]])}" for k in tol
                            if k != "fold_outcome")
            folds = " and classifies folds" if tol.get("fold_outcome") else ""
            runs = (f", the median of {lev.runs} runs at mesh shifts "
                    f"{', '.join(f'{x:g}' for x in lev.mesh_shifts)} of an element"
                    if lev.mesh_shifts else "")
            why = (f"level {name!r} ({lev.surface_element_m * 1e6:g} µm elements{runs}) is the"
                   f" cheapest whose measured errors meet the tolerance: {got or 'ok'}{folds}")
            if rejected:
                why += "; cheaper levels miss it: " + "; ".join(rejected)
            why += _checked(lev)
            return LevelChoice(level=name, reason=why, tolerance=tol)
        rejected.append(f"{name} ({', '.join(miss)})")
    for key in tol:  # name the first key no level meets
        if not any(not _misses(lev, {key: tol[key]}) for lev in lv.values()):
            if key == "fold_outcome":
                best = "no level classifies folds"
            else:
                errs = [(_worst(lev, key), n) for n, lev in lv.items()
                        if lev.errors.get(_ERROR_KEY[key]) is not None]
                best = (f"the best measured is {min(errs)[1]} with {_fmt(key, min(errs)[0])}"
                        " (on the reference set and the check scenes)"
                        if errs else "no level has it measured")
            raise SceneError(f"no accuracy level meets {key} = {tol[key]!r}: {best}",
                             source=source, table="tolerance", key=key)
    raise SceneError("no single accuracy level meets all of " + ", ".join(
        f"{k} = {v!r}" for k, v in tol.items()) + ": " + "; ".join(rejected),
        source=source, table="tolerance", key=next(iter(tol)))


def resolves_folds(scene_or_meta: Mapping) -> bool:
    """Whether a scene's mesh can classify folds: its surface element is no coarser than
    that of the coarsest level that classifies folds (a scene: ``mesh.surface_element``;
    a scene's meta: ``surface_element_m`` or its ``level``)."""
    h = None
    if "mesh" in scene_or_meta:
        h = scene_or_meta["mesh"].get("surface_element")
    elif scene_or_meta.get("surface_element_m") is not None:
        h = scene_or_meta["surface_element_m"]
    elif scene_or_meta.get("level") in levels():
        h = levels()[scene_or_meta["level"]].surface_element_m
    if h is None:
        return False
    ok = [lev.surface_element_m for lev in levels().values() if lev.classifies_folds]
    return bool(ok) and float(h) <= max(ok) * (1 + 1e-9)
