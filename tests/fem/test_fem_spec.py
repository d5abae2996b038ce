"""Typed scene specs (fem.problem.spec): every table and key checked, the errors name them.

The property test gives every table misspelt, missing, mistyped and out-of-range keys;
the named cases are the ones a new user ran into (issue 19): each is an error naming
the table and the key, ``fem run`` exits 2 and writes nothing.
"""

from __future__ import annotations

import copy
import difflib
import math
import subprocess
import sys
import tomllib
from dataclasses import MISSING
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from toml_text import toml_text

from fem.apps.cli import main
from fem.problem.scene import build, load_scene, make_mesh
from fem.problem.spec import (
    MAX_DOFS,
    TABLES,
    SceneError,
    SceneSpec,
    check_tables,
    default,
    estimate_dofs,
    required,
    rules,
)

REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "fem" / "scenes"

#: A valid scene with every table (a coarse, short run).
FULL = {
    "geometry": {"radius": 8.5e-6, "substrate_width": 60e-6, "substrate_thickness": 20e-6},
    "material": {"shear_modulus": 1.89e3, "bulk_ratio": 2000, "hold_increments": 4},
    "loading": {"depth": 2e-6, "approach_speed": 1e-6, "hold": 0.5, "slide_speed": 1e-6,
                "slide_distance": 1e-6, "initial_gap": 0.0, "retract_distance": 0.0,
                "retract_speed": 1e-6, "stop": "end", "peak_drop": 0.25},
    "mesh": {"surface_element": 2e-6, "growth": 1.3, "max_element": 4e-6,
             "fine_margin": 2e-6, "fine_depth": 3e-6, "shift": 0.0, "max_dofs": 100000},
    "boundary": {"bottom": "fixed", "sides": "roller"},
    "contact": {"penalty": 100.0, "curvature": "converged"},
    "output": {"snapshot_interval": 1e-6},
    "solver": {"max_increment": 0.25, "rtol": 1e-4, "max_iterations": 20,
               "stall_band": [0.7, 1.3], "line_search": True, "indefinite": "lu",
               "max_wall_time": 60.0},
    "interface": {"sigma_max": 2.5e3, "delta_f": 2e-6, "stiffness": 2e11,
                  "reversible": False, "viscosity": 0.0, "tangent": "implex",
                  "implex_tolerance": 0.05},
    "selfcontact": {"enabled": True, "penalty": 100.0},
    "damping": {"factor": 0.01, "max_scale": 4.0},
    "layer": {"thickness": 1e-6, "modulus_ratio": 2.0},
    "folds": {"min_size": 0.5e-6, "min_elements": 2, "release_travel": 1e-6,
              "slip_drop": 0.25, "match_distance": 3e-6},
}

#: Values of the wrong type for each kind of key.
WRONG_TYPE = {"float": [True, "x", [1.0], {"a": 1}], "int": [1.5, True, "3", [2]],
              "bool": [1, "yes", 0.0], "str": [1, True, 2.5, ["a"]],
              "pair": [1.0, [1.0], ["a", "b"], "x"]}


def test_full_scene_is_valid_and_builds():
    spec = SceneSpec.from_dict(FULL)
    assert spec.interface.sigma_max == 2.5e3 and spec.layer.modulus_ratio == 2.0
    b = build(spec)
    assert set(b.extras) == {"cohesive", "selfcontact", "damping", "layer"}
    assert b.mesh.n_dofs == estimate_dofs(spec)


def test_every_table_key_has_a_rule_and_a_default_or_is_required():
    """[solver] is fem.solve.solver.SolverOptions: its every field has a rule here."""
    for name, cls in TABLES.items():
        keys = rules(name)
        assert set(keys) == set(cls.__dataclass_fields__), name
        for key in keys:
            assert (key in required(name)) == (default(name, key) is MISSING), (name, key)
        assert set(FULL[name]) <= set(keys)


def test_defaults_and_derived_defaults():
    minimal = {t: FULL[t] for t in ("geometry", "material", "loading", "mesh")}
    minimal = copy.deepcopy(minimal)
    for t, keep in (("material", ["shear_modulus"]), ("mesh", ["surface_element"]),
                    ("loading", required("loading"))):
        minimal[t] = {k: minimal[t][k] for k in keep}
    s = SceneSpec.from_dict(minimal)
    assert s.mesh.max_element == pytest.approx(20e-6 / 12, rel=1e-15)
    assert s.mesh.fine_depth == pytest.approx(2e-6 + 1e-6, rel=1e-15)
    assert s.loading.retract_speed == s.loading.approach_speed
    assert s.selfcontact.enabled is False and s.interface is None and s.damping is None
    assert s.mesh.growth == 1.15 and s.material.bulk_ratio == 5000 and s.mesh.max_dofs == MAX_DOFS
    with_itf = SceneSpec.from_dict({**minimal, "interface": {"sigma_max": 1e3, "delta_f": 1e-6}})
    assert with_itf.selfcontact.enabled is True and with_itf.interface.stiffness == 2e11
    # the canonical dict is what was given; defaults=True resolves everything
    assert s.to_dict() == minimal
    full = s.to_dict(defaults=True)
    assert full["mesh"]["max_element"] == s.mesh.max_element and "interface" not in full
    assert SceneSpec.from_dict(full).to_dict(defaults=True) == full


def test_to_dict_keeps_values_as_written():
    """An integer written for a float key stays an integer in the canonical dict (the
    scene hash's input), while the typed attribute is a float."""
    d = copy.deepcopy(FULL)
    d["interface"]["sigma_max"] = 2500
    s = SceneSpec.from_dict(d)
    assert isinstance(s.interface.sigma_max, float)
    assert s.to_dict()["interface"]["sigma_max"] == 2500
    assert type(s.to_dict()["interface"]["sigma_max"]) is int


def test_updated_revalidates_and_rederives():
    s = SceneSpec.from_dict({t: FULL[t] for t in ("geometry", "material", "loading", "mesh")})
    t = s.updated({"geometry": {"substrate_thickness": 40e-6}, "mesh": {"max_element": None}})
    assert t.geometry.substrate_thickness == 40e-6 and s.geometry.substrate_thickness == 20e-6
    with pytest.raises(SceneError) as e:
        s.updated({"mesh": {"surface_element": -1.0}})
    assert (e.value.table, e.value.key) == ("mesh", "surface_element")


def test_example_scene_files_parse_and_mesh_counts_are_exact():
    for path in sorted(SCENES.glob("*.toml")):
        s = load_scene(path)
        assert s.source == str(path)
        assert s.to_dict() == tomllib.loads(path.read_text())
        assert estimate_dofs(s) == make_mesh(s).n_dofs


@pytest.mark.parametrize("h, growth, max_element, shift, width", [
    (0.3e-6, 3.0, 0.5e-6, 0.37e-6, 60e-6), (1e-6, 1.0, 0.5e-6, 0.0, 200e-6),
    (2.5e-6, 1.5, 3e-6, 0.37e-6, 200e-6), (0.25e-6, 1.15, None, 0.1e-6, 120e-6),
])
def test_dof_estimate_equals_the_mesh(h, growth, max_element, shift, width):
    d = copy.deepcopy({t: FULL[t] for t in ("geometry", "material", "loading")})
    d["geometry"]["substrate_width"] = width
    d["mesh"] = {"surface_element": h, "growth": growth, "shift": shift}
    if max_element:
        d["mesh"]["max_element"] = max_element
    s = SceneSpec.from_dict(d)
    assert estimate_dofs(s) == make_mesh(s).n_dofs


def _with(table: str, key: str, value, base: dict = FULL) -> dict:
    d = copy.deepcopy(base)
    d.setdefault(table, {})[key] = value
    return d


def _without(table: str, key: str) -> dict:
    d = copy.deepcopy(FULL)
    del d[table][key]
    return d


#: The cases of the issue: (scene, table, key, words in the message).
NAMED = [
    (_with("interface", "stifness", 1e9), "interface", "stifness", "did you mean 'stiffness'"),
    (_with("mesh", "grwoth", 1.2), "mesh", "grwoth", "did you mean 'growth'"),
    (_with("geometry", "radius", -8.5e-6), "geometry", "radius", "> 0"),
    (_with("geometry", "radius", 0.0), "geometry", "radius", "> 0"),
    (_with("material", "shear_modulus", -1.0), "material", "shear_modulus", "> 0"),
    (_with("loading", "depth", -1e-6), "loading", "depth", ">= 0"),
    (_with("loading", "depth", 9e-6), "loading", "depth", "probe radius"),
    (_with("geometry", "substrate_thickness", 2e-6), "loading", "depth", "thickness"),
    (_with("interface", "sigma_max", -2.5e3), "interface", "sigma_max", "> 0"),
    (_with("interface", "delta_f", 0.0), "interface", "delta_f", "> 0"),
    (_with("interface", "delta_f", 1e-9), "interface", "delta_f", "sigma_max / stiffness"),
    (_with("loading", "hold", math.nan), "loading", "hold", "nan"),
    (_with("loading", "hold", True), "loading", "hold", "number"),
    (_with("loading", "hold", "x"), "loading", "hold", "number"),
    (_with("loading", "approach_speed", math.inf), "loading", "approach_speed", "finite"),
    (_with("loading", "approach_speed", 0.0), "loading", "approach_speed", "> 0"),
    (_with("loading", "slide_speed", -1e-6), "loading", "slide_speed", "> 0"),
    (_with("mesh", "surface_element", -1e-6), "mesh", "surface_element", "> 0"),
    (_with("mesh", "surface_element", 0.0), "mesh", "surface_element", "> 0"),
    (_with("mesh", "surface_element", 1e-9), "mesh", "surface_element", "max_dofs"),
    (_with("output", "snapshot_interval", 0.0), "output", "snapshot_interval", "> 0"),
    (_with("output", "snapshot_interval", -1e-6), "output", "snapshot_interval", "> 0"),
    (_without("interface", "sigma_max"), "interface", "sigma_max", "missing"),
    (_with("loading", "stop", "never"), "loading", "stop", "'end', 'peak', 'release'"),
    (_with("boundary", "sides", "rollers"), "boundary", "sides", "did you mean 'roller'"),
    (_with("solver", "max_iteration", 5), "solver", "max_iteration", "'max_iterations'"),
    (_with("solver", "indefinite", "cholesky"), "solver", "indefinite", "'lu', 'shift'"),
    ({**FULL, "interfce": {}}, "", "interfce", "did you mean 'interface'"),
    ({k: v for k, v in FULL.items() if k != "mesh"}, "mesh", "", "missing table"),
]


@pytest.mark.parametrize("scene, table, key, words", NAMED,
                         ids=[f"{t}.{k}" for _, t, k, _ in NAMED])
def test_named_bad_scenes(scene, table, key, words):
    with pytest.raises(SceneError) as e:
        SceneSpec.from_dict(scene, source="bad.toml")
    err = e.value
    assert (err.source, err.table, err.key) == ("bad.toml", table, key)
    assert str(err).startswith("bad.toml: ") and words in str(err)
    if table:
        assert f"[{table}]" in str(err)
    if key:
        assert key in str(err)


# -- the property test ----------------------------------------------------------------

def _misspell(key: str, data) -> str:
    op = data.draw(st.sampled_from(["drop", "swap", "double", "replace"]))
    i = data.draw(st.integers(0, len(key) - 1))
    if op == "drop" and len(key) > 1:
        return key[:i] + key[i + 1:]
    if op == "swap" and i < len(key) - 1:
        return key[:i] + key[i + 1] + key[i] + key[i + 2:]
    if op == "double":
        return key[:i] + key[i] + key[i:]
    c = data.draw(st.sampled_from("abcdefghijklmnopqrstuvwxyz_"))
    return key[:i] + c + key[i + 1:]


def _out_of_range(rule, data):
    """A value outside ``rule`` (None when the rule has no range)."""
    kind = rule.kind
    if kind == "str":
        return "not-a-choice" if rule.choices else None
    if kind == "bool":
        return None
    if kind == "pair":
        return [1.3, 0.7]
    options = []
    if rule.gt is not None:
        options += [rule.gt, rule.gt - 1.0]
    if rule.ge is not None:
        options += [rule.ge - 1.0, rule.ge - 1e-3]
    if rule.lt is not None:
        options += [rule.lt, rule.lt + 1.0]
    if rule.le is not None:
        options += [rule.le + 1.0]
    if kind == "float":
        options += [math.nan, -math.inf] + ([] if rule.inf else [math.inf])
    if not options:
        return None
    v = data.draw(st.sampled_from(options))
    return int(math.floor(v)) if kind == "int" and math.isfinite(v) else v


def bad_scene(data) -> tuple[dict, str, str, str]:
    """A mutation of FULL: (scene, table, key, kind)."""
    table = data.draw(st.sampled_from(sorted(TABLES)))
    kinds = ["misspelt", "mistyped", "out_of_range"] + (["missing"] if required(table) else [])
    kind = data.draw(st.sampled_from(kinds))
    table_rules = rules(table)
    d = copy.deepcopy(FULL)
    if kind == "missing":
        key = data.draw(st.sampled_from(required(table)))
        del d[table][key]
        return d, table, key, kind
    key = data.draw(st.sampled_from(sorted(table_rules)))
    if kind == "misspelt":
        bad = _misspell(key, data)
        if bad in table_rules:
            bad = key + "x"
        d[table][bad] = d[table].pop(key, 1.0)
        return d, table, bad, kind
    rule = table_rules[key]
    if kind == "mistyped":
        d[table][key] = data.draw(st.sampled_from(WRONG_TYPE[rule.kind]))
        return d, table, key, kind
    value = _out_of_range(rule, data)
    if value is None:  # no range to leave: a wrong type instead
        value, kind = data.draw(st.sampled_from(WRONG_TYPE[rule.kind])), "mistyped"
    d[table][key] = value
    return d, table, key, kind


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_property_every_bad_key_is_named(data):
    scene, table, key, kind = bad_scene(data)
    with pytest.raises(SceneError) as e:
        SceneSpec.from_dict(scene, source="prop.toml")
    err = e.value
    assert (err.source, err.table, err.key) == ("prop.toml", table, key), (kind, str(err))
    assert f"[{table}] {key}" in str(err)
    if kind == "misspelt":  # the suggestion is the nearest valid key
        valid = list(rules(table))
        near = difflib.get_close_matches(key, valid, n=1, cutoff=0.5)
        if near:
            assert f"did you mean {near[0]!r}" in str(err)
        assert all(v in str(err) for v in valid)


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_property_fem_run_exits_2_and_writes_nothing(tmp_path_factory, data):
    scene, table, key, _ = bad_scene(data)
    tmp = tmp_path_factory.mktemp("bad")
    path = tmp / "scene.toml"
    path.write_text(toml_text(scene))
    out = tmp / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()
    assert sorted(p.name for p in tmp.iterdir()) == ["scene.toml"]


def test_toml_writer_round_trips():
    assert tomllib.loads(toml_text(FULL)) == FULL


@pytest.mark.parametrize("table, key, value, words", [
    ("interface", "stifness", 1e9, "did you mean 'stiffness'"),
    ("mesh", "surface_element", 1e-9, "max_dofs"),
])
def test_python_m_fem_run_bad_scene(tmp_path, table, key, value, words):
    path = tmp_path / "bad.toml"
    path.write_text(toml_text(_with(table, key, value)))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "fem", "run", str(path), "--out", str(out),
                        "--quiet"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert f"{path}: [{table}] {key}:" in p.stderr and words in p.stderr
    assert not out.exists()


def test_check_tables_partial():
    check_tables({"loading": {"stop": "peak"}, "solver": {"rtol": 1e-4}}, source="p.toml",
                 prefix="scene.")
    with pytest.raises(SceneError) as e:
        check_tables({"loading": {"stpo": "peak"}}, source="p.toml", prefix="scene.")
    assert (e.value.table, e.value.key) == ("scene.loading", "stpo")
    assert "did you mean 'stop'" in str(e.value)
    with pytest.raises(SceneError) as e:
        check_tables({"damping": {"factor": -1}}, source="p.toml", prefix="scene.")
    assert (e.value.table, e.value.key) == ("scene.damping", "factor")
    with pytest.raises(SceneError) as e:
        check_tables({"dampign": {}}, source="p.toml", prefix="scene.")
    assert (e.value.table, e.value.key) == ("scene", "dampign")


@settings(max_examples=40, deadline=None)
@given(h=st.floats(0.3e-6, 4e-6), growth=st.floats(1.0, 3.0),
       max_element=st.one_of(st.none(), st.floats(0.1e-6, 8e-6)),
       shift=st.floats(-5e-6, 5e-6), width=st.floats(30e-6, 120e-6),
       fine_depth=st.one_of(st.none(), st.floats(0.5e-6, 15e-6)))
def test_property_dof_bounds_bracket_the_mesh(h, growth, max_element, shift, width,
                                              fine_depth):
    """The cheap bounds that decide when the exact count is needed hold, and the count
    is the mesh's."""
    from fem.problem.spec import _bands, _lines_at_least, _lines_at_most

    d = copy.deepcopy({t: FULL[t] for t in ("geometry", "material", "loading")})
    d["geometry"]["substrate_width"] = width
    d["mesh"] = {"surface_element": h, "growth": growth, "shift": shift}
    if max_element is not None:
        d["mesh"]["max_element"] = max_element
    if fine_depth is not None:
        d["mesh"]["fine_depth"] = fine_depth
    s = SceneSpec.from_dict(d)
    mesh = make_mesh(s)
    for axis, lines in zip(_bands(s), (mesh.nx, mesh.ny), strict=True):
        lo = _lines_at_least(*axis, h, s.mesh.max_element)
        hi = _lines_at_most(*axis, h, s.mesh.max_element)
        assert lo <= lines <= hi, (axis, lo, lines, hi)
    assert estimate_dofs(s) == mesh.n_dofs
