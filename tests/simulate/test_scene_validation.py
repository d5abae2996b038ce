"""Scenes and pipelines checked once at the edge (fem.problem.spec), with hashes that keep
their meaning: stored results of existing scenes are found again."""

from __future__ import annotations

import copy
import hashlib
import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from toml_text import toml_text

from afmconfocal.cli import main as afm_main
from afmconfocal.simulate import Effects, make_scene, run_scenes, scene_hash
from afmconfocal.simulate.scenes import PAPER, SLIDE_DISTANCE, merge_scene
from afmconfocal.workflow.pipeline import _SWEEP_RULES, _TABLE_KEYS, load_pipeline
from fem.problem.spec import SceneError, default, rules

REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "fem" / "scenes"

#: scene_hash of the example scene files (read as TOML, cwd without paper_prony.json)
#: computed by the code before typed specs (commit ee1bbf3).
GOLDEN_FILE_HASHES = {
    "paper_elastic.toml": "4746bb45671f4ebd",
    "paper_fig5_sigma2p5.toml": "109b61eb24c65e2a",
    "paper_fig5_sigma3_w1.toml": "a303c5e1307c854c",
    "paper_fig5_sigma3_w15.toml": "0667ff2d9ae6b4a2",
    "paper_fig5_sigma5p5.toml": "d29f437fd29a6ce8",
    "paper_sn2_sigma8.toml": "dc25e0b85fa71cab",
    "paper_visco_w20.toml": "7e2ec48186cf7c35",
    "paper_visco_w4.toml": "410b36acc88c72d5",
    "quick.toml": "e337e82af255dfc2",
}
#: ... and of scenes made by make_scene (same commit).
GOLDEN_MADE = {
    "plain": (dict(d_over_R=0.4, v=1e-6), "03ec5f6658a30407"),
    "adh": (dict(d_over_R=0.3, v=2e-6, effects=Effects(sigma_max=5.5e3), level="standard"),
            "64a170c67e323751"),
    "off": (dict(d_over_R=0.2, v=1e-5, effects=Effects(self_contact="off")),
            "262b745c5bad86b2"),
}


def _old_hash(scene: dict) -> str:
    """The scene hash as it was defined before typed specs (store version 1)."""
    physics = {k: v for k, v in scene.items() if k != "meta"}
    text = "1:" + json.dumps(physics, sort_keys=True, separators=(",", ":"), default=str)
    prony = scene.get("material", {}).get("prony")
    if prony and Path(prony).is_file():
        text += hashlib.sha256(Path(prony).read_bytes()).hexdigest()
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def test_example_scene_file_hashes_are_unchanged(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # the relative prony path is not a file here
    for name, h in GOLDEN_FILE_HASHES.items():
        raw = tomllib.loads((SCENES / name).read_text())
        assert scene_hash(raw) == h == _old_hash(raw), name
    assert set(GOLDEN_FILE_HASHES) == {p.name for p in SCENES.glob("*.toml")}


@pytest.mark.parametrize("name", sorted(GOLDEN_MADE))
def test_made_scene_hashes_are_unchanged(name):
    kw, h = GOLDEN_MADE[name]
    sc = make_scene(**kw)
    assert scene_hash(sc) == h == _old_hash(sc)


def test_pipeline_sweep_hashes_match_the_old_definition():
    """Every scene of the shipped pipelines hashes as before (its stored result is reused)."""
    from afmconfocal.workflow.pipeline import expand_sweep

    n = 0
    for path in sorted((REPO / "pipelines").glob("*.toml")):
        pl = load_pipeline(path)
        for sw in pl.sweeps:
            for sc in expand_sweep(sw, prony=REPO / "fem/scenes/paper_prony.json",
                                   level=pl.level, scene=pl.scene):
                assert scene_hash(sc) == _old_hash(sc)
                n += 1
    assert n >= 20


def test_defaults_live_in_one_place():
    assert PAPER["stiffness"] == default("interface", "stiffness") == 2e11
    assert Effects().stiffness == PAPER["stiffness"] and Effects().delta_f == PAPER["delta_f"]
    sc = make_scene()
    assert sc["meta"]["d_over_R"] == PAPER["d_over_R"] == 0.4
    assert sc["loading"]["slide_speed"] == PAPER["slide_speed"] == 1e-6
    assert sc["loading"]["slide_distance"] == SLIDE_DISTANCE == 10e-6


@pytest.mark.parametrize("kw, key", [
    (dict(sigma_max=-1.0), "sigma_max"), (dict(sigma_max=math.nan), "sigma_max"),
    (dict(delta_f=0.0), "delta_f"), (dict(stiffness=math.inf), "stiffness"),
    (dict(self_contact="yes"), "self_contact"), (dict(reversible=1), "reversible"),
    (dict(layer=(1e-6,)), "layer"), (dict(layer=(1e-6, -2.0)), "layer"),
    (dict(damping=-0.1), "damping"), (dict(prony=3), "prony"),
])
def test_bad_effects_are_named(kw, key):
    with pytest.raises(SceneError) as e:
        Effects(**kw)
    assert e.value.key == key and key in str(e.value)


def test_make_and_merge_validate():
    with pytest.raises(SceneError) as e:
        make_scene(v=-1e-6)
    assert (e.value.table, e.value.key) == ("loading", "slide_speed")
    sc = make_scene()
    with pytest.raises(SceneError) as e:
        merge_scene(sc, {"interface": {"delta_f": 2e-6}}, source="p.toml [scene]")
    assert (e.value.table, e.value.key) == ("interface", "sigma_max")
    assert str(e.value).startswith("p.toml [scene]: [interface] sigma_max: missing")
    with pytest.raises(SceneError) as e:
        merge_scene(sc, {"mesh": {"grwoth": 1.2}})
    assert "did you mean 'growth'" in str(e.value)


def test_run_scenes_reports_an_invalid_scene_and_goes_on(tmp_path):
    bad = make_scene()
    bad["mesh"]["surface_element"] = -1.0  # edited after make_scene checked it
    worse = copy.deepcopy(bad)
    worse["loading"]["hold"] = True
    rep = run_scenes([bad, worse], tmp_path / "store")
    assert rep.simulated == 0 and len(rep.failed) == 2
    assert "[mesh] surface_element" in rep.failed["invalid-0"]
    assert "[loading] hold" in rep.failed["invalid-1"]


# -- pipelines ------------------------------------------------------------------------

BASE = {
    "pipeline": {"name": "t", "level": "fast", "jobs": 1},
    "simulate": {"from": "lateral", "viscoelastic": False, "sigma_max": 5.5e3,
                 "delta_f": 2e-6, "max_scenes": 2, "slide_distance": 6e-6,
                 "self_contact": "auto", "reversible": False, "damping": 0.01},
    "report": {"title": "T", "snapshots": 1},
    "scene": {"loading": {"stop": "peak"}, "damping": {"factor": 0.01, "max_scale": 4.0},
              "solver": {"rtol": 1e-4, "max_iterations": 20}},
    "fold_map": {"W_ad": [5e-3], "d_over_R": 0.4, "v": 1e-6, "level": "fast",
                 "slide_distance": 6e-6, "viscoelastic": False, "sigma_lo": 1e3,
                 "sigma_hi": 12e3, "steps": 1},
    "sweep": [{"name": "s", "d_over_R": [0.4], "v": [1e-6], "sigma_max": [2.5e3, 5.5e3],
               "delta_f": [2e-6], "levels": ["fast"], "slide_distance": 6e-6,
               "viscoelastic": False, "reversible": False, "self_contact": "auto",
               "damping": 0.01, "scene": {"solver": {"max_wall_time": 60.0}}}],
}
WRONG = {"float": [True, "x", {"a": 1}], "int": [1.5, True, "3"], "bool": [1, "yes"],
         "str": [1, True, 2.5]}


def test_pipeline_toml_writer_round_trips_and_base_is_valid(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(toml_text(BASE))
    assert tomllib.loads(p.read_text()) == BASE
    pl = load_pipeline(p)
    assert pl.name == "t" and len(pl.sweeps) == 1


def _out_of_range(rule):
    if rule.kind == "str":
        return "not-a-choice" if rule.choices else None
    for bound, delta in ((rule.gt, 0.0), (rule.ge, -1.0), (rule.lt, 0.0), (rule.le, 1.0)):
        if bound is not None:
            v = bound + delta
            return int(v) if rule.kind == "int" else v
    return math.nan if rule.kind == "float" else None


def bad_pipeline(data) -> tuple[dict, str, str, str]:
    """A mutation of BASE: (pipeline, table named in the error, key, kind)."""
    d = copy.deepcopy(BASE)
    where = data.draw(st.sampled_from(["pipeline", "simulate", "report", "fold_map",
                                       "scene", "sweep"]))
    kind = data.draw(st.sampled_from(["misspelt", "mistyped", "out_of_range"]))
    if where == "scene":
        table = data.draw(st.sampled_from(sorted(d["scene"])))
        target, label, table_rules = d["scene"][table], f"scene.{table}", rules(table)
    elif where == "sweep":
        target, label, table_rules = d["sweep"][0], "sweep 1", _SWEEP_RULES
    else:
        target, label, table_rules = d[where], where, _TABLE_KEYS[where]
    key = data.draw(st.sampled_from(sorted(table_rules)))
    if kind == "misspelt":
        bad = key[:-1] + ("x" if key[-1] != "x" else "y")
        target[bad] = target.pop(key, 1.0)
        return d, _label(label, target), bad, kind
    rule = table_rules[key]
    value = _out_of_range(rule) if kind == "out_of_range" else None
    if value is None:
        value, kind = data.draw(st.sampled_from(WRONG[rule.kind])), "mistyped"
    if key in target and isinstance(target[key], list) and key != "W_ad":
        target[key] = [value]  # a sweep axis: one bad element of the list
    else:
        target[key] = [value] if key == "W_ad" else value
    return d, _label(label, target), key, kind


def _label(label: str, target: dict) -> str:
    """A sweep is named by its number and (possibly just broken) name."""
    return f"{label} ({target.get('name', 'unnamed')})" if label == "sweep 1" else label


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_property_every_bad_pipeline_key_is_named(tmp_path_factory, data):
    d, table, key, kind = bad_pipeline(data)
    tmp = tmp_path_factory.mktemp("pl")
    path = tmp / "p.toml"
    path.write_text(toml_text(d))
    with pytest.raises(SceneError) as e:
        load_pipeline(path)
    err = e.value
    assert (err.source, err.table, err.key) == (str(path), table, key), (kind, str(err))
    assert f"[{table}] {key}" in str(err)
    out = tmp / "out"
    assert afm_main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()


@pytest.mark.parametrize("edit, table, key, words", [
    (lambda d: d["pipeline"].update(dta="../sample_data"), "pipeline", "dta",
     "did you mean 'data'"),
    (lambda d: (d["scene"].update(interface={"delta_f": 2e-6}), d["sweep"][0].pop(
        "sigma_max")), "interface", "sigma_max", "missing required key"),
    (lambda d: d["scene"].update(geometry={"substrate_thickness": 3e-6}), "loading", "depth",
     "below the substrate thickness"),
])
def test_afmconfocal_run_bad_pipeline(tmp_path, edit, table, key, words):
    d = copy.deepcopy(BASE)
    edit(d)
    path = tmp_path / "p.toml"
    path.write_text(toml_text(d))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "afmconfocal", "run", str(path), "--out",
                        str(out), "--quiet"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert f"[{table}] {key}:" in p.stderr and words in p.stderr and str(path) in p.stderr
    assert not out.exists()


def test_viscoelastic_sweep_without_a_fit_fails_at_load(tmp_path):
    d = copy.deepcopy(BASE)
    d["sweep"][0]["viscoelastic"] = True
    path = tmp_path / "p.toml"
    path.write_text(toml_text(d))
    with pytest.raises(SceneError) as e:
        load_pipeline(path)
    assert (e.value.table, e.value.key) == ("sweep 1 (s)", "viscoelastic")
