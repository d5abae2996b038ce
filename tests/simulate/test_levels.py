"""Accuracy levels: the versioned levels.json, level = "auto", and what a level may claim
(a fold outcome only from a level that classifies folds, a peak only where one was passed)."""

from __future__ import annotations

import json
import math
import statistics

import numpy as np
import pandas as pd
import pytest
from toml_text import toml_text

import afmconfocal.simulate.levels as L
from afmconfocal.simulate import LEVELS, make_scene
from afmconfocal.workflow.pipeline import expected_outcomes, load_pipeline
from fem.problem.spec import SceneError


def _lv(name, h, F, x=0.1, folds=False, size=None):
    return L.Level(name=name, surface_element_m=h, rtol=1e-8, classifies_folds=folds,
                   errors={"F_peak": F, "x_peak": x, "fold_size_m": size})


TABLE = {"coarse": _lv("coarse", 1e-6, 0.20), "mid": _lv("mid", 0.5e-6, 0.04, folds=True,
                                                          size=0.8e-6),
         "fine": _lv("fine", 0.25e-6, 0.01, x=0.02, folds=True, size=0.3e-6),
         "unmeasured": _lv("unmeasured", 0.1e-6, None, x=None, folds=True)}


# -- the data file ----------------------------------------------------------------------

def test_levels_json_schema_and_the_names_scenes_use():
    d = json.loads(L.LEVELS_FILE.read_text())
    assert d["schema"] == L.SCHEMA
    lv = L.levels()
    for name in ("fast", "standard", "converged"):  # pipelines and tests use these
        assert name in lv and name in LEVELS
    # the existing levels keep their meshes (scene hashes, stored results)
    assert LEVELS["fast"] == {"surface_element": 1e-6, "rtol": 1e-6}
    assert LEVELS["standard"] == {"surface_element": 0.4e-6, "rtol": 1e-8}
    assert LEVELS["converged"] == {"surface_element": 0.2e-6, "rtol": 1e-9}
    work = [v.work for v in lv.values()]
    assert all(w is not None for w in work) and work == sorted(work)  # cheapest first
    single = [v.surface_element_m for v in lv.values() if not v.mesh_shifts]
    assert single == sorted(single, reverse=True)  # single runs: coarser is cheaper
    for name, v in d["levels"].items():
        assert isinstance(v["classifies_folds"], bool), name
        assert set(v["errors"]) <= {"F_peak", "x_peak", "fold_size_m"}, name
        for e in v["errors"].values():
            assert e is None or (math.isfinite(e) and e >= 0), name
        assert v["evidence"] in ("measured", "cited", "not measured"), name
        if v["evidence"] == "measured":
            assert v["errors"]["F_peak"] is not None and v["cost"]["dofs"] > 0, name


def test_measured_errors_follow_from_the_runs_in_the_file():
    """Each measured level's F_peak error is the worst run against the reference median
    (recomputed here from the per-run summaries the file keeps)."""
    d = json.loads(L.LEVELS_FILE.read_text())
    runs = d.get("runs")
    if not runs:
        pytest.skip("levels.json has no per-run summaries")
    for name, v in d["levels"].items():
        if v["evidence"] != "measured":
            continue
        worst = 0.0
        for scene, ref in d["reference_set"].items():
            if ref["role"] != "reference":
                continue
            key = f"{v['surface_element_m']:.3g}"
            if key not in runs[scene] or ref["h_m"] >= v["surface_element_m"]:
                continue
            fine = [r["F_peak_N"] for r in runs[scene][f"{ref['h_m']:.3g}"].values()]
            assert ref["F_peak_N"] == pytest.approx(statistics.median(fine), rel=1e-12)
            at = runs[scene][key]
            if v.get("mesh_shifts"):  # an ensemble level: the median of its runs
                if not all(f"{s:g}" in at for s in v["mesh_shifts"]):
                    continue
                got = [statistics.median(at[f"{s:g}"]["F_peak_N"] for s in v["mesh_shifts"])]
            else:
                got = [r["F_peak_N"] for r in at.values()]
            for f in got:
                worst = max(worst, abs(f / ref["F_peak_N"] - 1))
        assert v["errors"]["F_peak"] == pytest.approx(worst, rel=1e-9), name


# -- level = "auto" ---------------------------------------------------------------------

def test_auto_picks_the_cheapest_level_meeting_the_tolerance():
    ch = L.choose_level({"F_peak": 0.05}, table=TABLE)
    assert ch.level == "mid"
    assert "coarse (F_peak 20 % > 5 %)" in ch.reason and "'mid'" in ch.reason
    assert L.choose_level({"F_peak": 0.5}, table=TABLE).level == "coarse"
    assert L.choose_level({"F_peak": 0.5, "fold_outcome": True}, table=TABLE).level == "mid"
    assert L.choose_level({"x_peak": 0.05}, table=TABLE).level == "fine"
    assert L.choose_level({"fold_size": 0.5e-6}, table=TABLE).level == "fine"
    # a level whose error is not measured is never taken for it
    assert L.choose_level({"F_peak": 0.011, "fold_outcome": True}, table=TABLE).level == "fine"


def test_auto_says_how_the_levels_claims_held_outside_the_reference_set():
    """The choice's reason says on how many check scenes the level's claims held, and by
    how much they were missed there; a level held everywhere says so without numbers."""
    import dataclasses

    table = dict(TABLE)
    table["mid"] = dataclasses.replace(TABLE["mid"], checked={
        "scenes": 4, "passed": 2, "F_peak_max": 0.116, "x_peak_max": 0.09,
        "fold_disagrees": 1})
    ch = L.choose_level({"F_peak": 0.15}, table=table)
    assert ch.level == "mid"
    assert ch.reason.endswith("held on 2 of 4 check scenes (F_peak off by up to 11.6 % there, "
                              "fold outcome differed on 1)")
    # a claim that did not carry over: missed by more than the tolerance on the check
    # scenes, so the next finer level is taken, and the reason says why
    ch = L.choose_level({"F_peak": 0.05}, table=table)
    assert ch.level == "fine"
    assert "mid (F_peak 11.6 % > 5 % on the check scenes)" in ch.reason
    assert L.choose_level({"x_peak": 0.05}, table=table).level == "fine"
    table["mid"] = dataclasses.replace(TABLE["mid"], checked={
        "scenes": 4, "passed": 4, "F_peak_max": 0.03, "x_peak_max": 0.02})
    assert L.choose_level({"F_peak": 0.05}, table=table).reason.endswith(
        "held on 4 of 4 check scenes")
    assert "check scenes" not in L.choose_level({"F_peak": 0.05}, table=TABLE).reason


def test_the_levels_file_states_each_levels_check_scenes():
    """levels.json keeps, per level, how its claims held on the check scenes, recomputed
    here from the file's check rows."""
    d = json.loads(L.LEVELS_FILE.read_text())
    for name, v in d["levels"].items():
        rows = [r for r in d["checks"] if r["level"] == name]
        if not rows:
            assert "checked" not in v
            continue
        c = v["checked"]
        assert (c["scenes"], c["passed"]) == (len(rows), sum(r["pass"] for r in rows))
        assert c["F_peak_max"] == pytest.approx(max(r["F_peak_error"] for r in rows))
        assert L.levels()[name].checked["passed"] == c["passed"]


def test_the_reports_level_table_says_how_the_claims_held_outside_the_reference_set():
    from afmconfocal.workflow.accuracy import level_table

    t = level_table().set_index("level")
    for name, lv in L.levels().items():
        got = t.loc[name, "check scenes passed"]
        if lv.checked:
            assert got == f"{lv.checked['passed']} of {lv.checked['scenes']}"
            assert t.loc[name, "F_peak error on check scenes, largest (%)"] == pytest.approx(
                100 * lv.checked["F_peak_max"])
        else:
            assert pd.isna(got)


def test_an_unmeetable_tolerance_names_the_key_and_the_best_level():
    with pytest.raises(SceneError) as e:
        L.choose_level({"F_peak": 0.001}, table=TABLE)
    assert e.value.key == "F_peak" and "fine" in str(e.value) and "1 %" in str(e.value)
    with pytest.raises(SceneError) as e:
        L.choose_level({"F_peak": 0.5, "fold_outcome": True},
                       table={"coarse": TABLE["coarse"]})
    assert e.value.key == "fold_outcome" and "classifies folds" in str(e.value)
    # met on the reference set but missed on the check scenes: refused, naming the
    # level's error there
    import dataclasses

    missed = {"fine": dataclasses.replace(TABLE["fine"], checked={
        "scenes": 4, "passed": 2, "F_peak_max": 0.078, "x_peak_max": 0.09})}
    with pytest.raises(SceneError) as e:
        L.choose_level({"F_peak": 0.05}, table=missed)
    assert e.value.key == "F_peak" and "fine with 7.8 %" in str(e.value)
    # each key met by some level, but not both by one
    with pytest.raises(SceneError, match="no single accuracy level"):
        L.choose_level({"F_peak": 0.05, "x_peak": 0.05},
                       table={"a": _lv("a", 1e-6, 0.01, x=0.2), "b": _lv("b", 5e-7, 0.2,
                                                                        x=0.01)})


@pytest.mark.parametrize("tol, key", [({"F_peek": 0.05}, "F_peek"), ({"F_peak": -1.0}, "F_peak"),
                                      ({"fold_outcome": "yes"}, "fold_outcome"), ({}, "")])
def test_bad_tolerance_keys_and_values(tol, key):
    with pytest.raises(SceneError) as e:
        L.choose_level(tol, table=TABLE)
    assert e.value.key == key
    if key == "F_peek":
        assert "F_peak" in str(e.value)  # the nearest valid key


def _meetable() -> dict:
    """A tolerance the measured levels of levels.json meet (all of them: the cheapest wins)."""
    real = L.levels()
    measured = [n for n, v in real.items() if v.errors.get("F_peak") is not None]
    if not measured:
        pytest.skip("no measured level in levels.json")
    return {"F_peak": max(real[n].errors["F_peak"] for n in measured) * 1.01}


def test_make_scene_auto_says_which_level_and_why():
    tol = _meetable()
    sc = make_scene(level="auto", tolerance=tol)
    assert sc["meta"]["level"] == L.choose_level(tol).level
    assert sc["mesh"]["surface_element"] == LEVELS[sc["meta"]["level"]]["surface_element"]
    assert sc["meta"]["level_choice"].startswith(f"level {sc['meta']['level']!r}")
    with pytest.raises(ValueError, match="needs a tolerance"):
        make_scene(level="auto")
    with pytest.raises(ValueError, match="for level 'auto'"):
        make_scene(level="fast", tolerance={"F_peak": 0.1})


def _pipeline(tmp_path, pipeline: dict):
    p = tmp_path / "p.toml"
    p.write_text(toml_text({"pipeline": {"name": "t", **pipeline}}))
    return p


def test_pipeline_tolerance_validation(tmp_path):
    with pytest.raises(SceneError) as e:
        load_pipeline(_pipeline(tmp_path, {"level": "auto"}))
    assert (e.value.table, e.value.key) == ("pipeline", "tolerance")
    with pytest.raises(SceneError) as e:
        load_pipeline(_pipeline(tmp_path, {"level": "fast", "tolerance": {"F_peak": 0.1}}))
    assert e.value.key == "tolerance"
    with pytest.raises(SceneError) as e:
        load_pipeline(_pipeline(tmp_path, {"level": "auto", "tolerance": {"Fpeak": 0.1}}))
    assert (e.value.table, e.value.key) == ("pipeline.tolerance", "Fpeak")
    assert "F_peak" in str(e.value) and "p.toml" in str(e.value)
    with pytest.raises(SceneError) as e:
        load_pipeline(_pipeline(tmp_path, {"level": "auto", "tolerance": {"F_peak": "5%"}}))
    assert e.value.key == "F_peak"
    with pytest.raises(SceneError) as e:
        load_pipeline(_pipeline(tmp_path, {"level": "quick"}))
    assert e.value.key == "level" and "auto" in str(e.value)


def test_pipeline_auto_resolves_to_a_level_with_its_reason(tmp_path):
    tol = _meetable()
    real = L.levels()
    measured = [n for n, v in real.items() if v.errors.get("F_peak") is not None]
    pl = load_pipeline(_pipeline(tmp_path, {"level": "auto", "tolerance": tol}))
    assert pl.level == measured[0] == L.choose_level(tol).level  # the cheapest
    assert pl.level_choice and "cheapest" in pl.level_choice


def test_pipeline_auto_in_fold_map_and_sweep_levels(tmp_path):
    """``"auto"`` in ``[fold_map] level`` and a sweep's ``levels`` takes the level the
    ``[pipeline] tolerance`` picks (once for the file); without a tolerance it is refused,
    naming the table that asked for it."""
    from afmconfocal.workflow.pipeline import expand_sweep, fold_map_base

    tol = _meetable()
    chosen = L.choose_level(tol).level
    other = next(n for n in L.levels() if n != chosen)
    d = {"pipeline": {"name": "t", "level": other, "tolerance": tol},
         "sweep": [{"name": "s", "sigma_max": [2.5e3], "levels": ["auto", other, chosen]}],
         "fold_map": {"W_ad": [5e-3], "level": "auto"}}
    p = tmp_path / "p.toml"
    p.write_text(toml_text(d))
    pl = load_pipeline(p)
    assert pl.level == other  # the pipeline's own level is not "auto": unchanged
    assert pl.fold_map["level"] == chosen and fold_map_base(pl, None)["level"] == chosen
    assert pl.sweeps[0]["levels"] == [chosen, other]  # "auto" resolved, named once
    scenes = expand_sweep(pl.sweeps[0], prony=None, level=pl.level)
    assert sorted(sc["meta"]["level"] for sc in scenes) == sorted([chosen, other])
    assert pl.level_choice and chosen in pl.level_choice
    del d["pipeline"]["tolerance"]
    p.write_text(toml_text(d))
    with pytest.raises(SceneError, match=r"in \[fold_map\]") as e:
        load_pipeline(p)
    assert (e.value.table, e.value.key) == ("pipeline", "tolerance")
    d["fold_map"]["level"] = other
    p.write_text(toml_text(d))
    with pytest.raises(SceneError, match=r"in \[sweep 1\]"):
        load_pipeline(p)
    del d["pipeline"]  # no [pipeline] table at all: the same refusal
    p.write_text(toml_text(d))
    with pytest.raises(SceneError, match=r"in \[sweep 1\]"):
        load_pipeline(p)


# -- what a level may claim ---------------------------------------------------------------

@pytest.fixture
def two_levels(tmp_path, monkeypatch):
    """A levels file where ``fast`` does not classify folds and ``standard`` does."""
    d = {"schema": L.SCHEMA, "levels": {
        "fast": {"surface_element_m": 1e-6, "rtol": 1e-6, "classifies_folds": False,
                 "errors": {"F_peak": 0.2}, "spread": {"F_peak": 0.01},
                 "cost": {"wall_time_s": 10.0, "dofs": 1000, "newton_iterations": 100},
                 "evidence": "measured"},
        "standard": {"surface_element_m": 0.4e-6, "rtol": 1e-8, "classifies_folds": True,
                     "errors": {"F_peak": 0.03}, "spread": {"F_peak": 0.02},
                     "cost": {"wall_time_s": 100.0, "dofs": 5000, "newton_iterations": 300},
                     "evidence": "measured"}}}
    p = tmp_path / "levels.json"
    p.write_text(json.dumps(d))
    monkeypatch.setattr(L, "LEVELS_FILE", p)
    return p


def _sim(level, fold=True, x_peak=4e-6, x_end=10e-6, F=500e-9):
    from afmconfocal.workflow.report import SimulatedCurve

    x = np.linspace(0, x_end, 50)
    return SimulatedCurve(label=f"s_{level}", meta={"level": level, "sigma_max_Pa": 5e3,
                                                     "W_ad_J_m2": 5e-3, "effects": ["elastic"]},
                          summary={"F_peak_N": F, "x_peak_m": x_peak, "fold_detected": fold,
                                   "fold_before_peak": fold, "fold_size_at_peak_m": 1.5e-6,
                                   "fold_size_max_m": 2e-6},
                          x_m=x, force_N=F * np.minimum(x / x_peak, 1.0))


def test_report_shows_no_fold_outcome_from_a_level_that_cannot_classify(two_levels, tmp_path):
    from afmconfocal.workflow.report import ReportData, _sim_table, write_report

    data = ReportData(simulated=[_sim("fast"), _sim("standard")])
    t = _sim_table(data).set_index("scene")
    for col in ("fold detected", "fold before peak", "fold size at peak (µm)"):
        assert t.loc["s_fast", col] == L.NOT_RESOLVED
    assert t.loc["s_standard", "fold before peak"] is True
    assert t.loc["s_standard", "fold size at peak (µm)"] == pytest.approx(1.5)
    page = write_report(data, tmp_path / "r").read_text()
    assert "Accuracy and cost" in page and L.NOT_RESOLVED in page
    assert (tmp_path / "r" / "accuracy_frontier.png").is_file()
    out = expected_outcomes([{"fold": True, "source": "x"}], data.simulated).set_index("scene")
    assert out.loc["s_fast", "fold_before_peak"] == L.NOT_RESOLVED
    assert out.loc["s_fast", "agrees"] is None
    assert bool(out.loc["s_standard", "agrees"]) is True


def test_a_run_that_did_not_pass_its_peak_is_a_lower_bound(two_levels):
    from afmconfocal.workflow.accuracy import peak_reached, uncertainty_table

    ends = _sim("standard", x_peak=9.9e-6)  # the maximum is at the end of the slide
    ok = _sim("standard")
    assert not peak_reached(ends.summary, ends.x_m) and peak_reached(ok.summary, ok.x_m)
    t = uncertainty_table([ends, ok])
    assert pd.isna(t.loc[0, "F_peak (nN)"]) and t.loc[0, "peak reached"] == "no"
    assert t.loc[0, "F_L max, no peak (nN, lower bound)"] == pytest.approx(500.0)
    assert t.loc[1, "F_peak (nN)"] == pytest.approx(500.0)
    assert t.loc[1, "± mesh (nN)"] == pytest.approx(10.0)  # standard's 2 % spread


def test_resolves_folds_by_mesh_size(two_levels):
    assert not L.resolves_folds({"level": "fast"})
    assert L.resolves_folds({"level": "standard"})
    assert L.resolves_folds({"mesh": {"surface_element": 0.25e-6}})
    assert not L.resolves_folds({"surface_element_m": 0.5e-6})
    assert not L.resolves_folds({})


def test_finer_level_is_the_next_finer_mesh(two_levels):
    from afmconfocal.workflow.accuracy import finer_level

    assert finer_level("fast") == "standard" and finer_level("standard") is None


def test_the_finest_level_classifies_folds_and_every_level_says_what_it_guarantees():
    lv = L.levels()
    finest = min(lv.values(), key=lambda v: v.surface_element_m)
    assert finest.classifies_folds
    for v in lv.values():
        assert v.guarantee, v.name
        if not v.classifies_folds:
            assert "not classify folds" in v.guarantee.lower(), v.name


def test_the_convergence_table_gives_no_fold_from_a_mesh_that_cannot_see_it(two_levels):
    from afmconfocal.workflow.accuracy import guard_fold_columns

    cv = pd.DataFrame({"surface_element_m": [1e-6, 0.4e-6], "fold_size_at_peak_m": [3e-6, None],
                       "F_peak_N": [1e-7, 2e-7]})
    t = guard_fold_columns(cv)
    assert t.fold_size_at_peak_m[0] == L.NOT_RESOLVED and pd.isna(t.fold_size_at_peak_m[1])
    p = guard_fold_columns(cv, for_plot=True)
    assert np.isnan(p.fold_size_at_peak_m[0]) and p.fold_size_at_peak_m[1] == 0.0
    assert list(t.F_peak_N) == [1e-7, 2e-7]
