"""Declarative pipelines (TOML): batch a lab folder, fit the rheology, simulate, report.

A pipeline file (paths relative to the file)::

    [pipeline]
    name = "sample"
    data = "../sample_data"        # the lab folder for `batch` (optional)
    rheology = "../sample_data/rheology_sylgard60.tsv"   # Prony fit (optional)
    # prony = "fit.json"           # or a ready Prony material file (afmconfocal.prony/1)
    level = "fast"                 # accuracy level of the scenes, or "auto" with
    # tolerance = { F_peak = 0.05, fold_outcome = true }   # the cheapest level meeting it
    jobs = 2                       # local worker processes
    # scheduler = "tcp://127.0.0.1:8786"   # run scenes on a Dask cluster instead

    [simulate]                     # scenes the experiments call for (optional)
    from = "lateral"               # one scene per analysed lateral test
    viscoelastic = false           # true: the Prony fit as the substrate
    sigma_max = 5.5e3              # interface (Pa); omit for no adhesion
    delta_f = 2e-6
    max_scenes = 4
    slide_distance = 6e-6          # omit: 2.5 x the measured x_peak (6-30 um)

    [[simulate.interface]]         # another interface for some lab files (optional,
    files = "strong_*"             # repeatable): a glob on the file name (relative to
    sigma_max = 8e3                # `data`); the first match wins, others take the
    delta_f = 2e-6                 # interface of [simulate]

    [[sweep]]                      # explicit grids (optional, repeatable)
    name = "fig5"
    d_over_R = [0.4]
    v = [1e-6]
    sigma_max = [2.5e3, 5.5e3]     # or W_ad = [...] with delta_f, or delta_f = [...]
    delta_f = [2e-6]
    levels = ["fast"]              # several levels: a convergence/cost table ("auto":
                                   # the level [pipeline] tolerance picks; also in
                                   # [fold_map] level)
    # surface_element = [0.4e-6]   # or explicit element sizes (m), and mesh_shift =
                                   # [0, 0.05e-6, ...] (m): each mesh also moved along x
    # scene = { solver = { max_wall_time = 3600 } }   # fem tables for this sweep only,
                                   # merged after [scene] below

    [scene]                        # fem tables merged into every sweep / fold-map scene
    solver = { rtol = 1e-4 }       # (optional; e.g. the paper scenes' solver, damping, stop)
    damping = { factor = 0.01 }

    [[expect]]                     # an outcome the simulation should reproduce (optional,
    sweep = "fig5"                 # repeatable): scenes of that sweep matching the given
    sigma_max = 2.5e3              # sigma_max / W_ad / delta_f / d_over_R / v / viscoelastic
    fold = false                   # fold at or before F_peak expected?
    source = "Fig. 5c"             # shown in the report's outcome table

    [fit_interface]                # fit sigma_max, delta_f to the lateral tests (optional;
    budget = 40                    # keys: afmconfocal.fit.config.FitConfig, docs/fit_interface.md)
    sigma_max = [1e3, 20e3]
    delta_f = [0.5e-6, 5e-6]

    [confocal]                     # how the batch analyses confocal stacks (optional)
    skin_thickness = 2e-7          # unlabelled skin of the PDMS surface, m (the sample's
                                   # stated labelling; omit: no skin, the cusp model)
    files = "*_confocal.tif"       # the stacks it applies to (glob on the name relative
                                   # to `data`; default every stack)

    [report]
    title = "Sample data: measured and simulated"
    check_level = true             # rerun one scene at the next finer level: the
                                   # estimated error of the level (accuracy section)

``afmconfocal run PIPELINE --out DIR`` writes ``DIR/batch/``, ``DIR/prony/``,
``DIR/store/`` (results by scene hash, reused on the next run),
``DIR/agreement.csv`` (measured against simulated per lateral test,
:mod:`afmconfocal.workflow.agreement`) and ``DIR/report/index.html``, and ends with a
summary line.
"""

from __future__ import annotations

import difflib
import itertools
import json
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.confocal.pipeline import MAX_SKIN_M
from afmconfocal.simulate import Effects, make_scene, run_scenes, scene_from_lateral
from afmconfocal.simulate.levels import NOT_RESOLVED, resolves_folds
from afmconfocal.simulate.scenes import LEVELS, PAPER, SLIDE_DISTANCE, merge_scene
from afmconfocal.simulate.store import SceneStore
from afmconfocal.util.atomic import check_out_dir, output_lock, write_text
from afmconfocal.workflow.batch import StackOptions
from afmconfocal.workflow.cache import file_key, fresh, mark
from fem.problem.spec import Rule, SceneError, check_keys, check_tables

__all__ = ["Pipeline", "PipelineSummary", "expand_sweep", "expected_outcomes", "interface_for",
           "lateral_scenes", "load_pipeline",
           "run_pipeline"]


@dataclass
class Pipeline:
    """A parsed pipeline file."""

    path: Path
    name: str
    data: Path | None
    rheology: Path | None
    level: str
    jobs: int
    scheduler: str | None
    simulate: dict
    sweeps: list[dict]
    report: dict
    fold_map: dict = field(default_factory=dict)
    prony: Path | None = None
    scene: dict = field(default_factory=dict)
    expect: list[dict] = field(default_factory=list)
    #: ``level = "auto"``: the tolerance and why the level was picked
    tolerance: dict = field(default_factory=dict)
    level_choice: str | None = None
    fit_interface: dict = field(default_factory=dict)
    #: ``[confocal]``: how the batch analyses its stacks
    confocal: StackOptions = field(default_factory=StackOptions)


# [[expect]] keys matched against a scene's meta (value within 1e-6 relative)
_EXPECT_MATCH = {"sigma_max": "sigma_max_Pa", "W_ad": "W_ad_J_m2", "delta_f": "delta_f_m",
                 "d_over_R": "d_over_R", "v": "v_m_per_s"}


@dataclass
class PipelineSummary:
    """What a pipeline run did."""

    files: int = 0
    failures: int = 0
    scenes_simulated: int = 0
    scenes_reused: int = 0
    scenes_failed: int = 0
    wall_time_s: float = 0.0
    report: Path | None = None
    steps: dict[str, float] = field(default_factory=dict)
    level: str = ""
    level_choice: str | None = None

    def line(self) -> str:
        return (f"{self.files} files, {self.failures} failures; scenes: "
                f"{self.scenes_simulated} simulated, {self.scenes_reused} reused, "
                f"{self.scenes_failed} failed; {self.wall_time_s:.1f} s → {self.report}"
                + (f"\nlevel {self.level} (auto): {self.level_choice}" if self.level_choice
                   else ""))


#: A level name, or "auto" (the cheapest level meeting [pipeline] tolerance)
_LEVEL = Rule("str", choices=(*LEVELS, "auto"))
_SELF_CONTACT = Rule("str", choices=("auto", "on", "off"))
#: The keys of each single table of a pipeline file and what they accept.
_TABLE_KEYS: dict[str, dict[str, Rule]] = {
    "pipeline": {"name": Rule("str"), "data": Rule("str"), "rheology": Rule("str"),
                 "prony": Rule("str"), "level": _LEVEL, "jobs": Rule("int", ge=1),
                 "scheduler": Rule("str")},
    "simulate": {"from": Rule("str", choices=("lateral",)), "viscoelastic": Rule("bool"),
                 "sigma_max": Rule("float", gt=0), "delta_f": Rule("float", gt=0),
                 "W_ad": Rule("float", gt=0), "max_scenes": Rule("int", ge=0),
                 "slide_distance": Rule("float", gt=0), "self_contact": _SELF_CONTACT,
                 "reversible": Rule("bool"), "damping": Rule("float", ge=0)},
    "report": {"title": Rule("str"), "snapshots": Rule("int", ge=0),
               "check_level": Rule("bool")},
    # skin: m, below 2 µm (analyse_record's bound; 0.2 for 0.2 µm fails here)
    "confocal": {"skin_thickness": Rule("float", ge=0, lt=MAX_SKIN_M), "files": Rule("str")},
    "fold_map": {"W_ad": Rule("float", gt=0), "d_over_R": Rule("float", gt=0, lt=1),
                 "v": Rule("float", gt=0), "level": _LEVEL,
                 "slide_distance": Rule("float", gt=0), "viscoelastic": Rule("bool"),
                 "sigma_lo": Rule("float", gt=0), "sigma_hi": Rule("float", gt=0),
                 "steps": Rule("int", ge=0)},
}
#: Keys of a ``[[simulate.interface]]`` table (``files`` required, and a strength).
_INTERFACE_RULES: dict[str, Rule] = {
    "files": Rule("str"), "sigma_max": Rule("float", gt=0), "delta_f": Rule("float", gt=0),
    "W_ad": Rule("float", gt=0)}
#: Keys of a ``[[sweep]]`` table that take a number or a list (``*_AXES``) or one value.
_SWEEP_RULES: dict[str, Rule] = {
    "d_over_R": Rule("float", gt=0, lt=1), "v": Rule("float", gt=0),
    "sigma_max": Rule("float", gt=0), "W_ad": Rule("float", gt=0),
    "delta_f": Rule("float", gt=0), "levels": _LEVEL,
    "surface_element": Rule("float", gt=0), "mesh_shift": Rule("float"), "name": Rule("str"),
    "slide_distance": Rule("float", gt=0),
    "viscoelastic": Rule("bool"), "self_contact": _SELF_CONTACT, "reversible": Rule("bool"),
    "damping": Rule("float", ge=0),
}


def _check_list(value, rule: Rule, *, source: str, table: str, key: str, scalar: bool):
    """A list of values each checked by ``rule`` (or one value when ``scalar``)."""
    if not isinstance(value, list):
        if scalar:
            value = [value]
        else:
            raise SceneError(f"must be a list, not {value!r}", source=source, table=table,
                             key=key)
    if not value:
        raise SceneError("must not be empty", source=source, table=table, key=key)
    for v in value:
        check_keys({key: v}, {key: rule}, source=source, table=table)


def _check_file(path: Path, d: dict) -> None:
    """Every table and key of a parsed pipeline file (raises :class:`SceneError`)."""
    src = str(path)
    tables = {"pipeline", "simulate", "sweep", "fold_map", "report", "scene", "expect",
              "fit_interface", "confocal"}
    for name in d:
        if name not in tables:
            near = difflib.get_close_matches(str(name), sorted(tables), n=1, cutoff=0.5)
            raise SceneError(f"unknown table {name!r}" + (f"; did you mean {near[0]!r}?"
                             if near else "") + f"; valid: {', '.join(sorted(tables))}",
                             source=src, key=str(name))
    for name, rules in _TABLE_KEYS.items():
        if name not in d:
            continue
        values = d[name]
        if name == "fold_map" and isinstance(values, dict):  # W_ad: a list, required
            check_keys({k: v for k, v in values.items() if k != "W_ad"}, rules, source=src,
                       table=name)
            if "W_ad" not in values:
                raise SceneError("missing required key W_ad", source=src, table=name,
                                 key="W_ad")
            _check_list(values["W_ad"], rules["W_ad"], source=src, table=name, key="W_ad",
                        scalar=False)
            continue
        if name == "pipeline" and isinstance(values, dict):  # tolerance: a table
            _check_level_tolerance(values, src, _uses_auto(d))
            values = {k: v for k, v in values.items() if k != "tolerance"}
        if name == "simulate" and isinstance(values, dict) and "interface" in values:
            _check_interfaces(values["interface"], src)
            values = {k: v for k, v in values.items() if k != "interface"}
        check_keys(values, rules, source=src, table=name)
    if "pipeline" not in d:  # "auto" in [fold_map] or a sweep still needs the tolerance
        _check_level_tolerance({}, src, _uses_auto(d))
    if "scene" in d:
        check_tables(d["scene"], source=src, prefix="scene.")
    if "fit_interface" in d:
        from afmconfocal.fit.config import fit_config

        fit_config(d["fit_interface"], source=src)
    sweeps = d.get("sweep", [])
    if not isinstance(sweeps, list):
        raise SceneError("must be an array of tables ([[sweep]])", source=src, table="sweep")
    for i, sw in enumerate(sweeps):
        label = f"sweep {i + 1}"
        if not isinstance(sw, dict):
            raise SceneError("must be a table", source=src, table=label)
        label = f"sweep {i + 1} ({sw.get('name', 'unnamed')})"
        for key, value in sw.items():
            if key == "scene":
                check_tables(value, source=src, prefix=f"{label} scene.")
            elif key in _SWEEP_AXES:
                _check_list(value, _SWEEP_RULES[key], source=src, table=label, key=key,
                            scalar=True)
            else:  # one value (an unknown key: named with the nearest valid one)
                check_keys({key: value}, {**_SWEEP_RULES, "scene": Rule("str")},
                           source=src, table=label)
    expect = d.get("expect", [])
    if not isinstance(expect, list) or not all(isinstance(e, dict) for e in expect):
        raise SceneError("must be an array of tables ([[expect]])", source=src, table="expect")
    for i, e in enumerate(expect):
        bad = set(e) - set(_EXPECT_MATCH) - {"sweep", "viscoelastic", "fold", "source"}
        if bad or not isinstance(e.get("fold"), bool):
            raise SceneError("needs fold = true/false" + (
                f"; unknown keys {sorted(bad)}" if bad else ""), source=src,
                table=f"expect {i + 1}", key=sorted(bad)[0] if bad else "fold")


def _uses_auto(d: dict) -> str:
    """Where a parsed pipeline file asks for ``"auto"`` (``[pipeline] level``, ``[fold_map]
    level`` or a sweep's ``levels``): the first such table, or ``""``."""
    if d.get("pipeline", {}).get("level") == "auto":
        return "pipeline"
    fm = d.get("fold_map")
    if isinstance(fm, dict) and fm.get("level") == "auto":
        return "fold_map"
    for i, sw in enumerate(d.get("sweep", []) if isinstance(d.get("sweep"), list) else []):
        lv = sw.get("levels") if isinstance(sw, dict) else None
        if lv == "auto" or (isinstance(lv, list) and "auto" in lv):
            return f"sweep {i + 1}"
    return ""


def _check_level_tolerance(p: dict, src: str, auto: str) -> None:
    """``"auto"`` anywhere (``auto`` names the table, :func:`_uses_auto`) needs the
    ``[pipeline] tolerance`` table, and a tolerance needs an ``"auto"``."""
    from afmconfocal.simulate.levels import check_tolerance

    if "tolerance" in p:
        check_tolerance(p["tolerance"], source=src, table="pipeline.tolerance")
        if not auto:
            raise SceneError(f"a tolerance is for level = \"auto\", not {p.get('level')!r}",
                             source=src, table="pipeline", key="tolerance")
    elif auto:
        raise SceneError(f'level = "auto" (in [{auto}]) needs a tolerance table in '
                         '[pipeline], e.g. tolerance = { F_peak = 0.05, fold_outcome = true }',
                         source=src, table="pipeline", key="tolerance")


def _check_interfaces(items, src: str) -> None:
    """The ``[[simulate.interface]]`` tables: each a ``files`` glob and a strength."""
    if not isinstance(items, list) or not all(isinstance(e, dict) for e in items):
        raise SceneError("must be an array of tables ([[simulate.interface]])", source=src,
                         table="simulate", key="interface")
    for i, e in enumerate(items):
        label = f"simulate.interface {i + 1}"
        check_keys(e, _INTERFACE_RULES, source=src, table=label)
        for key in ("files",):
            if key not in e:
                raise SceneError(f"missing required key {key}", source=src, table=label,
                                 key=key)
        if "sigma_max" not in e and "W_ad" not in e:
            raise SceneError("needs sigma_max or W_ad", source=src, table=label,
                             key="sigma_max")


def interface_for(file: str | Path, sim: dict, data: Path | None) -> tuple[dict, str]:
    """The ``[simulate]`` settings with the interface of the first
    ``[[simulate.interface]]`` whose ``files`` glob matches ``file`` (its name relative to
    the data folder ``data``, else its name), and that glob (``""``: none matched). The
    entry's ``sigma_max`` / ``W_ad`` replace ``[simulate]``'s; ``delta_f`` is the entry's,
    else ``[simulate]``'s."""
    import fnmatch

    p = Path(file)
    try:
        name = p.resolve().relative_to(data.resolve()).as_posix() if data else p.name
    except ValueError:
        name = p.name
    base = {k: v for k, v in sim.items() if k != "interface"}
    for e in sim.get("interface", []):
        if fnmatch.fnmatch(name, e["files"]) or fnmatch.fnmatch(p.name, e["files"]):
            for k in ("sigma_max", "W_ad"):  # its strength; delta_f: its own, else
                base.pop(k, None)             # [simulate]'s
            return {**base, **{k: v for k, v in e.items() if k != "files"}}, e["files"]
    return base, ""


def load_pipeline(path: str | Path) -> Pipeline:
    """Read and check a pipeline file (paths resolved against its folder).

    Every table and key is checked (unknown, mistyped or out-of-range keys, with the
    nearest valid key), and so is every scene of the ``[[sweep]]`` tables and of the
    fold map as fem will read it (a viscoelastic sweep is checked as elastic: the Prony
    fit comes later).

    Raises
    ------
    ValueError
        Unknown tables or keys, bad values, or a missing data file; a
        :class:`fem.problem.spec.SceneError` names the file, the table and the key.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            d = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    _check_file(path, d)
    p = d.get("pipeline", {})
    base = path.parent

    def rel(key: str) -> Path | None:
        if key not in p:
            return None
        q = (base / p[key]).resolve()
        if not q.exists():
            raise SceneError(f"{p[key]!r}: {q} does not exist", source=str(path),
                             table="pipeline", key=key)
        return q

    level, choice = p.get("level", "fast"), None
    sweeps, fold_map = list(d.get("sweep", [])), dict(d.get("fold_map", {}))
    if _uses_auto(d):  # one choice for every "auto" of the file
        from afmconfocal.simulate.levels import choose_level

        choice = choose_level(p["tolerance"], source=str(path))
        level = choice.level if level == "auto" else level
        if fold_map.get("level") == "auto":
            fold_map["level"] = choice.level
        sweeps = [{**sw, "levels": _auto_levels(sw["levels"], choice.level)}
                  if "levels" in sw else sw for sw in sweeps]
    pl = Pipeline(path=path, name=p.get("name", path.stem), data=rel("data"),
                  rheology=rel("rheology"), level=level,
                  jobs=int(p.get("jobs", 1)), scheduler=p.get("scheduler"),
                  simulate=d.get("simulate", {}), sweeps=sweeps,
                  report=d.get("report", {}), fold_map=fold_map,
                  prony=rel("prony"), scene=d.get("scene", {}),
                  expect=list(d.get("expect", [])),
                  tolerance=dict(p.get("tolerance", {})),
                  level_choice=None if choice is None else choice.reason,
                  fit_interface=d.get("fit_interface", {}),
                  confocal=_confocal_options(d.get("confocal", {}), str(path)))
    _check_scenes(pl)
    return pl


def _confocal_options(c: dict, src: str) -> StackOptions:
    """The checked ``[confocal]`` table as :class:`StackOptions` (raises SceneError)."""
    if "files" in c and not c["files"]:
        raise SceneError("must be a non-empty glob", source=src, table="confocal", key="files")
    return StackOptions(skin_thickness_m=c.get("skin_thickness"), files=c.get("files", "*"))


def _auto_levels(levels, chosen: str):
    """A sweep's ``levels`` (one name or a list) with ``"auto"`` replaced by ``chosen``
    (a list keeps its order; a level named twice is run once)."""
    if not isinstance(levels, list):
        return chosen if levels == "auto" else levels
    return list(dict.fromkeys(chosen if lv == "auto" else lv for lv in levels))


def _check_scenes(pl: Pipeline) -> None:
    """Build every sweep scene (and a fold-map scene) once, so that fem's checks of the
    merged tables (e.g. a depth beyond the substrate) fail at load, not mid-run."""
    from afmconfocal.simulate.foldmap import _scene as fold_map_scene
    from afmconfocal.simulate.foldmap import fold_map

    ready = pl.prony if pl.prony is not None and pl.rheology is None else None
    fitted = pl.rheology is not None or pl.prony is not None
    for i, sw in enumerate(pl.sweeps):
        if sw.get("viscoelastic") and not fitted:
            raise SceneError("viscoelastic scenes need a Prony fit: set [pipeline] rheology "
                             "or prony", source=str(pl.path),
                             table=f"sweep {i + 1} ({sw.get('name', 'unnamed')})",
                             key="viscoelastic")
        stand_in = sw if ready is not None else {**sw, "viscoelastic": False}
        expand_sweep(stand_in, prony=ready, level=pl.level, scene=pl.scene,
                     source=f"{pl.path}: [[sweep]] {i + 1} ({sw.get('name', 'unnamed')})")
    fm = pl.fold_map
    if fm:
        if fm.get("viscoelastic") and not fitted:
            raise SceneError("a viscoelastic fold map needs a Prony fit: set [pipeline] "
                             "rheology or prony", source=str(pl.path), table="fold_map",
                             key="viscoelastic")
        base = fold_map_base(pl, ready)
        for end in ("sigma_lo", "sigma_hi"):
            sigma = float(fm.get(end, fold_map.__kwdefaults__[end]))
            for W in fm["W_ad"]:
                fold_map_scene(float(W), sigma, base)


def fold_map_base(pl: Pipeline, prony_json: Path | None) -> dict:
    """The ``base`` of :func:`afmconfocal.simulate.foldmap.fold_map` for a pipeline's
    ``[fold_map]`` (its defaults: the paper's d/R and speed, :data:`SLIDE_DISTANCE`)."""
    fm = pl.fold_map
    return {"d_over_R": fm.get("d_over_R", PAPER["d_over_R"]),
            "v": fm.get("v", PAPER["slide_speed"]), "level": fm.get("level", pl.level),
            "slide_distance": fm.get("slide_distance", SLIDE_DISTANCE),
            "prony": str(prony_json) if fm.get("viscoelastic") and prony_json else None,
            "scene": pl.scene}


def _matches(expect: dict, meta: dict) -> bool:
    if "sweep" in expect and meta.get("sweep") != expect["sweep"]:
        return False
    if "viscoelastic" in expect and (
            "viscoelastic" in meta.get("effects", [])) != bool(expect["viscoelastic"]):
        return False
    for key, name in _EXPECT_MATCH.items():
        if key in expect and (meta.get(name) is None or not np.isclose(
                float(meta[name]), float(expect[key]), rtol=1e-6, atol=0.0)):
            return False
    return True


def expected_outcomes(expect: list[dict], simulated: list) -> pd.DataFrame:
    """One row per expected outcome and matching simulated scene: the fold expected at or
    before F_peak, the simulated one (``fold_before_peak``) and whether they agree; an
    expectation without a simulated scene gets a row with ``agrees`` empty.

    Parameters
    ----------
    expect : list of dict
        The pipeline's ``[[expect]]`` tables.
    simulated : list of SimulatedCurve
        Simulated scenes (``meta`` and ``summary``).
    """
    rows = []
    for e in expect:
        hits = [s for s in simulated if _matches(e, s.meta)]
        for s in hits or [None]:
            meta, sm = ({}, {}) if s is None else (s.meta, s.summary)
            got = sm.get("fold_before_peak")
            if s is not None and not resolves_folds(meta):  # no claim from this level
                got = NOT_RESOLVED
            rows.append({
                "source": e.get("source", ""), "scene": "" if s is None else s.label,
                **{k: meta.get(k) for k in ("sigma_max_Pa", "W_ad_J_m2", "d_over_R",
                                            "v_m_per_s")},
                "viscoelastic": None if s is None else "viscoelastic" in meta.get(
                    "effects", []),
                "fold_expected": e["fold"], "fold_before_peak": got,
                "fold_size_at_peak_m": (sm.get("fold_size_at_peak_m") if got != NOT_RESOLVED
                                        else NOT_RESOLVED),
                "F_peak_N": sm.get("F_peak_N"),
                "agrees": None if got is None or got == NOT_RESOLVED
                else bool(got) == e["fold"]})
    return pd.DataFrame(rows)


#: Keys of a ``[[sweep]]`` table: its axes (lists), effects and the fem tables of ``scene``.
_SWEEP_AXES = ("d_over_R", "v", "sigma_max", "W_ad", "delta_f", "levels", "surface_element",
               "mesh_shift")
_SWEEP_KEYS = {*_SWEEP_AXES, "name", "slide_distance", "viscoelastic", "self_contact",
               "reversible", "damping", "scene"}


def _effects(spec: dict, prony: Path | None, **over) -> Effects:
    s = dict(spec, **over)
    sigma = s.get("sigma_max")
    delta_f = float(s.get("delta_f", PAPER["delta_f"]))
    W = s.get("W_ad")
    if W is not None and not isinstance(W, list):
        if sigma is None:  # W_ad and delta_f given: the strength follows
            sigma = 2 * float(W) / delta_f
        elif not isinstance(sigma, list):  # W_ad and sigma_max given: delta_f follows
            delta_f = 2 * float(W) / float(sigma)
    visco = bool(s.get("viscoelastic", False))
    if visco and prony is None:
        raise ValueError("viscoelastic scenes need a Prony fit: set [pipeline] rheology")
    return Effects(prony=str(prony) if visco else None,
                   sigma_max=None if sigma is None else float(sigma), delta_f=delta_f,
                   self_contact=s.get("self_contact", "auto"),
                   reversible=bool(s.get("reversible", False)),
                   damping=None if s.get("damping") is None else float(s["damping"]))


def expand_sweep(sweep: dict, *, prony: Path | None, level: str,
                 scene: dict | None = None, source: str = "[[sweep]]") -> list[dict]:
    """The scenes of a ``[[sweep]]`` table (the product of its lists), with the fem
    tables of ``scene`` (the pipeline's ``[scene]``) and then those of the sweep's own
    ``scene`` table merged into each; each validated by fem (errors name ``source``)."""
    axes = {k: (v if isinstance(v, list) else [v]) for k, v in sweep.items()
            if k in _SWEEP_AXES}
    axes.setdefault("levels", [level])
    axes.setdefault("delta_f", [PAPER["delta_f"]])
    keys = list(axes)
    scenes = []
    for values in itertools.product(*(axes[k] for k in keys)):
        a = dict(zip(keys, values, strict=True))
        eff = _effects(sweep, prony, delta_f=a["delta_f"], sigma_max=a.get("sigma_max"),
                       W_ad=a.get("W_ad"))
        sc = make_scene(d_over_R=float(a.get("d_over_R", PAPER["d_over_R"])),
                        v=float(a.get("v", PAPER["slide_speed"])), effects=eff,
                        level=a["levels"],
                        slide_distance=float(sweep.get("slide_distance", SLIDE_DISTANCE)),
                        name=sweep.get("name", "sweep"))
        if "surface_element" in a:  # an explicit mesh (a convergence study)
            sc["mesh"]["surface_element"] = float(a["surface_element"])
            sc["meta"]["surface_element_m"] = float(a["surface_element"])
        if "mesh_shift" in a:  # the same mesh moved along x (an ensemble per size)
            sc["mesh"]["shift"] = float(a["mesh_shift"])
            sc["meta"]["mesh_shift_m"] = float(a["mesh_shift"])
        sc["meta"]["sweep"] = sweep.get("name", "sweep")
        scenes.append(merge_scene(merge_scene(sc, scene or {}, source=source),
                                  sweep.get("scene", {}), source=source))
    return scenes


def run_pipeline(path: str | Path, out: str | Path, *, progress: bool = True
                 ) -> PipelineSummary:
    """Run a pipeline file into ``out`` (see the module docstring).

    ``out`` is locked while the run writes it: a second run on it raises ValueError
    at once, and finding data files never descends into it.
    """
    t0 = time.perf_counter()
    check_out_dir(out)
    pl = load_pipeline(path)
    with output_lock(out):
        return _run_locked(pl, Path(out), progress, t0)


def _run_locked(pl: Pipeline, out: Path, progress: bool, t0: float) -> PipelineSummary:
    from afmconfocal.workflow.batch import run_batch
    from afmconfocal.workflow.report import write_report

    summary = PipelineSummary()
    table = batch = None
    if pl.data is not None:
        t = time.perf_counter()
        b = run_batch(pl.data, out / "batch", progress=progress, jobs=pl.jobs,
                      cache=out / "cache" / "analysis", confocal=pl.confocal)
        batch = b.result
        table = batch.table
        summary.files, summary.failures = b.files, len(b.failed)
        summary.steps["batch"] = time.perf_counter() - t
    prony_json = None
    prony_png = None
    if pl.rheology is not None:
        t = time.perf_counter()
        prony_json, prony_png = _prony_fit(pl.rheology, out / "prony")
        if prony_json is None:
            summary.failures += 1
        summary.steps["prony"] = time.perf_counter() - t
    elif pl.prony is not None:  # a ready Prony material file
        prony_json = pl.prony
    scenes: list[dict] = []
    made_for: list[str | None] = []
    sim = pl.simulate
    if sim and table is not None and sim.get("from", "lateral") == "lateral":
        scenes, made_for = lateral_scenes(pl, table, prony_json)
    for sw in pl.sweeps:
        new = expand_sweep(sw, prony=prony_json, level=pl.level, scene=pl.scene)
        scenes += new
        made_for += [None] * len(new)
    store_root = out / "store"
    rep = None
    if scenes:
        t = time.perf_counter()
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=0, unit="scene", desc="simulate", disable=None)

        def tick(done: int, total: int) -> None:
            if bar is not None:
                bar.total = total
                bar.n = done
                bar.refresh()

        rep = run_scenes(scenes, store_root, jobs=pl.jobs, scheduler=pl.scheduler,
                         progress=tick)
        if bar is not None:
            bar.close()
        summary.scenes_simulated, summary.scenes_reused = rep.simulated, rep.reused
        summary.scenes_failed = len(rep.failed)
        summary.steps["simulate"] = time.perf_counter() - t
    fold_df = None
    if pl.fold_map:
        from afmconfocal.simulate.foldmap import fold_map

        t = time.perf_counter()
        fm = pl.fold_map
        base = fold_map_base(pl, prony_json)
        fold_df = fold_map(fm["W_ad"], store_root, sigma_lo=fm.get("sigma_lo", 1e3),
                           sigma_hi=fm.get("sigma_hi", 12e3), steps=int(fm.get("steps", 3)),
                           base=base, jobs=pl.jobs, scheduler=pl.scheduler,
                           folded=_folded_before_peak)
        summary.scenes_failed += int(fold_df.fold_detected.isna().sum())
        summary.steps["fold_map"] = time.perf_counter() - t
        write_text(out / "fold_map.csv", fold_df.to_csv(index=False))
    acc = _accuracy(pl, scenes, rep, store_root, summary)
    t = time.perf_counter()
    frames = _confocal_frames(batch, out / "confocal")
    data = _report_data(pl, batch, scenes, made_for, rep, SceneStore(store_root), prony_png)
    data.accuracy = acc
    _indentation_section(data, table, out / "batch", prony_json)
    data.confocal_frames = frames
    _fem_snapshots(data.simulated, limit=int(pl.report.get("snapshots", 2)))
    if fold_df is not None:
        fm_level = fold_map_base(pl, None)["level"]
        if resolves_folds({"level": fm_level}):
            data.fold_map = fold_df
        else:  # the fold map's level cannot classify folds: no map drawn from it
            data.notes = [*data.notes, f"fold map at level {fm_level}: {NOT_RESOLVED} "
                          "(fold_map.csv has the raw runs)"]
    summary.level, summary.level_choice = pl.level, pl.level_choice
    if data.agreement is not None:  # the report's agreement table (display units)
        write_text(out / "agreement.csv", data.agreement.to_csv(index=False))
    if pl.fit_interface and batch is not None:  # the interface fit and its report section
        from afmconfocal.fit.step import fit_for_pipeline

        t_fit = time.perf_counter()
        try:
            data.sections = [fit_for_pipeline(pl, batch, out, out / "report")[1]]
        except ValueError as exc:  # e.g. no lateral test: the rest of the report stands
            print(f"afmconfocal run: fit_interface: {exc}", file=sys.stderr)
            summary.failures += 1
        summary.steps["fit_interface"] = time.perf_counter() - t_fit
    summary.report = write_report(data, out / "report")
    summary.steps["report"] = time.perf_counter() - t
    summary.wall_time_s = time.perf_counter() - t0
    write_text(out / "pipeline_summary.json", json.dumps(
        {**{k: v for k, v in vars(summary).items() if k != "report"},
         "report": str(summary.report)}, indent=1) + "\n")
    return summary


def _accuracy(pl: Pipeline, scenes: list[dict], rep, store_root: Path, summary):
    """The accuracy section's data: levels used, the ``auto`` choice, and (``[report]
    check_level``) the cheapest finished scene rerun at the next finer level."""
    from afmconfocal.simulate.store import scene_hash
    from afmconfocal.workflow.accuracy import AccuracyData, check_at_finer_level

    acc = AccuracyData(used=tuple(dict.fromkeys(
        [pl.level, *(sc["meta"].get("level") for sc in scenes if sc["meta"].get("level"))])),
        choice=pl.level_choice)
    if not pl.report.get("check_level", False):
        acc.check_note = ("no finer-level estimate for these scenes (set [report] "
                          "check_level = true to rerun one at the next finer level)")
        return acc
    found = [(sc, rep.summaries.get(scene_hash(sc))) for sc in scenes] if rep is not None else []
    done = [(sc, sm) for sc, sm in found if sm is not None and sm.get("success") is not False]
    if not done:
        acc.check_note = "no finer-level estimate: no scene finished"
        return acc
    # the cheapest by a count that does not depend on the machine's load (DOFs × Newton
    # iterations, then the name), so that every run reruns the same scene
    sc, sm = min(done, key=lambda p: ((p[1].get("dofs") or 0) * (p[1].get(
        "newton_iterations") or 0), str(p[0]["meta"].get("name", ""))))
    t = time.perf_counter()
    acc.check, acc.check_note = check_at_finer_level(sc, sm, store_root, jobs=pl.jobs)
    summary.steps["check_level"] = time.perf_counter() - t
    return acc


def lateral_scenes(pl: Pipeline, table: pd.DataFrame, prony_json: Path | None
                   ) -> tuple[list[dict], list[str]]:
    """The scenes ``[simulate] from = "lateral"`` calls for, and the file name of the
    lateral test each is made for: one per distinct (interface, d/R, v) of the analysed
    lateral tests (at most ``max_scenes``), the interface of each test's
    ``[[simulate.interface]]`` (:func:`interface_for`), an elastic substrate with G∞ of the
    Prony fit (when there is one), and the pipeline's ``[scene]`` tables merged in."""
    sim = pl.simulate
    scenes: list[dict] = []
    made_for: list[str] = []
    lat = table[(table.kind == "lateral") & _ok(table)].dropna(
        subset=["d_over_R", "v_m_per_s"])
    specs = [interface_for(f, sim, pl.data) for f in lat.file]
    # distinct (interface, d/R, v) first: the scenes the experiments call for, without
    # repeats
    key = (pd.Series([g for _, g in specs], index=lat.index) + "@"
           + lat.d_over_R.round(2).astype(str) + "@"
           + lat.v_m_per_s.map("{:.3g}".format))
    lat = lat.assign(_key=key).drop_duplicates("_key")
    lat = lat.head(int(sim.get("max_scenes", len(lat))))
    g_inf = _prony_g_inf(prony_json)
    for _, row in lat.iterrows():
        spec, files = interface_for(row.file, sim, pl.data)
        eff = _effects(spec, prony_json)
        sc = scene_from_lateral(row.to_dict(), effects=eff, level=pl.level,
                                slide_distance=sim.get("slide_distance"))
        if eff.prony is None and g_inf is not None:  # elastic: the measured G_inf
            sc["material"]["shear_modulus"] = g_inf
            sc["meta"]["shear_modulus_Pa"] = g_inf
        sc["meta"]["interface_files"] = files
        scenes.append(merge_scene(sc, pl.scene, source=f"{pl.path}: [scene]"))
        made_for.append(Path(row.file).name)
    return scenes, made_for


def _indentation_section(data, table, batch_dir: Path, prony_json) -> None:
    """Modulus maps of the batch and E from indentation against 3·G of the Prony fit."""
    if table is None or "E_Pa" not in table:
        return
    from afmconfocal.indentation.compare import compare_with_prony

    maps = sorted((batch_dir / "maps").glob("*.modulus.png"))
    ind = table[(table.kind == "indentation") & _ok(table)].dropna(subset=["E_Pa"])
    rows, notes = [], []
    for file, g in ind.groupby("file", sort=True):
        E = float(g.E_Pa.median())
        row = {"file": Path(file).name, "curves": len(g), "model": g.model.iloc[0],
               "E median (kPa)": E / 1e3,
               "E range (kPa)": f"{g.E_Pa.min() / 1e3:.4g}–{g.E_Pa.max() / 1e3:.4g}"}
        if prony_json is not None:
            try:
                cmp = compare_with_prony(E, prony_json,
                                         contact_time_s=float(g.contact_time_s.iloc[0]))
            except (OSError, ValueError) as exc:
                notes.append(f"{Path(file).name}: no rheology comparison ({exc})")
            else:
                row.update({"3 G∞ (kPa)": cmp.E_from_G_inf_Pa / 1e3,
                            "E / 3 G∞ − 1 (%)": 100 * cmp.difference_G_inf,
                            "t_c (s)": cmp.contact_time_s,
                            "3 G(t_c) (kPa)": cmp.E_from_G_t_Pa / 1e3,
                            "E / 3 G(t_c) − 1 (%)": 100 * cmp.difference_G_t})
                if any(Path(m).name.removesuffix(".modulus.png").endswith(Path(file).name)
                       for m in maps):
                    notes.append(f"{Path(file).name} ({len(g)} curves): {cmp.sentence()} "
                                 "G(t) is the Prony relaxation modulus; E = 3G for ν = 0.5.")
        rows.append(row)
    data.modulus_maps = maps
    data.modulus_comparison = pd.DataFrame(rows) if rows else None
    data.modulus_notes = notes


def _folded_before_peak(summary: dict) -> bool:
    """The paper's classification: a fold at or before F_peak (``fold_detected`` for a
    summary without it)."""
    return bool(summary.get("fold_before_peak", summary.get("fold_detected", False)))


def _report_data(pl: Pipeline, batch, scenes, made_for, rep, store: SceneStore, prony_png):
    from afmconfocal.workflow.report import MeasuredCurve, ReportData, SimulatedCurve

    measured = []
    table = None if batch is None else batch.table
    if batch is not None:
        for _, row in table[(table.kind == "lateral") & _ok(table)].iterrows():
            r = batch.lateral[(row.file, row.curve)]
            measured.append(MeasuredCurve(Path(row.file).name, r.x_m, r.force_N,
                                          _num(row.d_over_R), _num(row.v_m_per_s),
                                          r.F_peak_N))
    simulated = []
    if rep is not None:
        from afmconfocal.simulate.store import scene_hash

        for sc, target in zip(scenes, made_for, strict=True):
            h = scene_hash(sc)
            if h not in rep.summaries:
                continue
            hist = pd.read_csv(store.path(h) / "history.csv")
            slide = hist.x_m > 0
            simulated.append(SimulatedCurve(
                label=f"{sc['meta'].get('name', '')} [{h[:8]}]", meta=sc["meta"],
                summary=rep.summaries[h], x_m=hist.x_m[slide].to_numpy(),
                force_N=hist.F_lateral_N[slide].to_numpy(), run_dir=store.path(h),
                measured=target))
    fold_rows = [{"sigma_max_Pa": s.meta.get("sigma_max_Pa"), "W_ad_J_m2": s.meta.get(
        "W_ad_J_m2"), "fold_detected": _folded_before_peak(s.summary)}
        for s in simulated if s.meta.get("sigma_max_Pa") is not None
        and "viscoelastic" not in s.meta.get("effects", [])  # the elastic plane
        and resolves_folds(s.meta)]  # a fold outcome only from a level that classifies
    conv = [{"sweep": s.meta.get("sweep"), "surface_element_m": s.meta["surface_element_m"],
             "mesh_shift_m": s.meta.get("mesh_shift_m", 0.0),
             "d_over_R": s.meta.get("d_over_R"), "sigma_max_Pa": s.meta.get("sigma_max_Pa"),
             "F_peak_N": s.summary.get("F_peak_N"), "x_peak_m": s.summary.get("x_peak_m"),
             "fold_nucleation_x_m": s.summary.get("fold_nucleation_x_m"),
             "fold_size_at_peak_m": s.summary.get("fold_size_at_peak_m"),
             "fold_size_max_m": s.summary.get("fold_size_max_m"),
             "dofs": s.summary.get("dofs"), "wall_time_s": s.summary.get("wall_time_s"),
             "wall_time_to_peak_s": s.summary.get("wall_time_to_peak_s"),
             "status": s.summary.get("message")}
            for s in simulated if "surface_element_m" in s.meta]
    convergence = (pd.DataFrame(conv).sort_values(["sweep", "surface_element_m", "mesh_shift_m"],
                                                  ascending=[True, False, True])
                   if conv else None)
    notes = [f"pipeline {pl.path.name}, accuracy level {pl.level}"
             + (" (level = \"auto\")" if pl.level_choice else "")]
    extra = {}
    if pl.expect:
        outcomes = expected_outcomes(pl.expect, simulated)
        judged = outcomes.agrees.dropna()
        unresolved = int((outcomes.fold_before_peak.astype(object) == NOT_RESOLVED).sum())
        notes.append(f"expected outcomes reproduced: {int(judged.sum())} of {len(outcomes)} "
                     f"(fold at or before F_peak; {len(outcomes) - len(judged) - unresolved} "
                     f"not simulated, {unresolved} {NOT_RESOLVED})")
        extra["Expected outcomes against the simulation (fold at or before F_peak)"] = outcomes
    agreement = None
    if batch is not None and simulated:
        from afmconfocal.workflow.agreement import TOLERANCE, agreement_table

        agreement = agreement_table(
            batch.lateral, simulated,
            {k: v.frames for k, v in batch.stacks.items() if v.frames is not None},
            data=pl.data)
        if agreement is not None:
            judged = agreement.agrees.dropna()
            notes.append(
                f"measured against simulated: {int(judged.sum())} of {len(agreement)} lateral "
                f"tests agree (F_peak within {100 * TOLERANCE.F_peak_rel:g} %, x_peak within "
                f"{TOLERANCE.x_peak_m * 1e6:g} µm, the same fold outcome); "
                f"{len(agreement) - len(judged)} not judged (a peak not reached)")
            coarse = sorted({str(s.meta.get("level")) for s in simulated
                             if not resolves_folds(s.meta)})
            if coarse:  # the chain's fold outcome, not a converged prediction
                notes.append(
                    f"the agreement table's simulated fold outcomes are fem's at the "
                    f"scenes' own mesh (level {', '.join(coarse)}): they check the "
                    f"measurement chain against the physics the files were recorded from; "
                    f"against the converged reference that level's fold outcome is "
                    f"{NOT_RESOLVED} (accuracy section)")
    if table is not None and pl.data is not None:  # file names relative to the data folder
        from afmconfocal.workflow.agreement import _rel

        table = table.assign(file=[_rel(f, pl.data) for f in table.file])
    return ReportData(title=pl.report.get("title", f"afmconfocal: {pl.name}"), batch=table,
                      agreement=agreement,
                      convergence=convergence,
                      measured=measured, simulated=simulated, prony_plot=prony_png,
                      fold_map=pd.DataFrame(fold_rows) if fold_rows else None,
                      notes=notes, extra_tables=extra)


def _prony_g_inf(prony_json: Path | None) -> float | None:
    """G∞ (Pa) of the pipeline's Prony fit (None without one)."""
    if prony_json is None:
        return None
    try:
        return float(json.loads(Path(prony_json).read_text())["G_inf_Pa"])
    except (OSError, ValueError, KeyError):
        return None


def _ok(table: pd.DataFrame) -> pd.Series:
    """Rows of the batch table without an error."""
    # an all-empty column reads back as float NaN: compare as text, NaN meaning no error
    return table.error.isna() | (table.error.astype(str) == "")


def _prony_fit(rheology: Path, dest: Path) -> tuple[Path | None, Path | None]:
    """The Prony fit of the rheology table into ``dest`` (``fit.json``, ``fit.png``), reused
    when the table did not change since it was written; ``(None, None)`` when it fails."""
    from afmconfocal.rheology import PronyFitError, RheologyTableError
    from afmconfocal.rheology.workflow import fit_file, write_fit

    fit_json, png = dest / "fit.json", dest / "fit.png"
    try:
        key = file_key(rheology, {"prony": "defaults"})
        if fresh(dest, key, (fit_json, png)):
            return fit_json, png
        fit, obj = fit_file(rheology)
        write_fit(fit, obj, json_path=fit_json, plot=png, title=rheology.name)
    except (RheologyTableError, PronyFitError, OSError) as exc:
        print(f"afmconfocal run: prony: {exc}", file=sys.stderr)
        return None, None
    mark(dest, key)
    return fit_json, png


def _confocal_frames(batch, out: Path, per_stack: int = 2) -> list[Path]:
    """Overlay frames of the batch's confocal stacks, from the batch's own analysis; a stack's
    folder (``frames.csv``, ``summary.json``, overlays) is rewritten only when it changed."""
    from afmconfocal.confocal.outputs import write_stack_outputs
    from afmconfocal.io import LoaderError
    from afmconfocal.workflow.batch import analyse_stack_file, reference_digest, skin_key

    if batch is None:
        return []
    frames: list[Path] = []
    for name, scan in batch.stacks.items():
        dest = out / Path(name).stem
        radius, skin = scan.radius_m, scan.skin_thickness_m
        key = file_key(name, {"confocal": "fast", "radius_m": radius,
                              "reference": reference_digest(name),
                              **skin_key(skin)})
        if not fresh(dest, key, (dest / "frames.csv",)):
            res = scan.stack
            if res is None:  # the batch read it from its cache: analyse it again
                try:
                    res = analyse_stack_file(name, radius, skin)
                except (LoaderError, ValueError) as exc:
                    print(f"afmconfocal run: confocal: {exc}", file=sys.stderr)
                    continue
            write_stack_outputs(res, dest, source=name, radius=radius, skin_thickness_m=skin)
            mark(dest, key)
        pngs = sorted(dest.glob("overlay_*.png"))
        if pngs:
            step = max(1, len(pngs) // per_stack)
            frames += pngs[::step][:per_stack]
    return frames


def _fem_snapshots(simulated, limit: int) -> None:
    """ε_xx snapshot figures (``fem plot``) of the first ``limit`` simulated scenes."""
    from fem.post.plot import plot_run

    for s in list(simulated)[:limit]:
        if s.run_dir is not None and not (s.run_dir / "fig3.png").is_file():
            try:
                plot_run(s.run_dir, out=s.run_dir / "fig3.png")
            except (OSError, ValueError, KeyError):
                continue


def _num(x) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if np.isfinite(v) else None
