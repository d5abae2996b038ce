"""Ensemble scenes: one scene at several mesh shifts, stated by the median of its runs."""

from __future__ import annotations

import json
import statistics

import pytest

import afmconfocal.simulate.levels as L
from afmconfocal.simulate import make_scene, run_scenes, scene_hash
from afmconfocal.simulate.ensemble import combine, is_ensemble, members
from afmconfocal.simulate.store import SceneStore


def _ensemble(shifts=(0.0, 0.5)):
    sc = make_scene(d_over_R=0.3, v=1e-6, slide_distance=2e-6, hold=1.0, name="ens")
    sc["meta"]["ensemble_shifts"] = list(shifts)
    return sc


def test_members_are_the_scene_moved_by_each_shift_and_hash_apart():
    sc = _ensemble()
    runs = members(sc)
    h = sc["mesh"]["surface_element"]
    assert [m["mesh"].get("shift", 0.0) for m in runs] == [0.0, 0.5 * h]
    assert [m["meta"]["ensemble_member"] for m in runs] == [0.0, 0.5]
    assert not any(is_ensemble(m) for m in runs) and is_ensemble(sc)
    hashes = {scene_hash(sc), *(scene_hash(m) for m in runs)}
    assert len(hashes) == 3  # the ensemble is not its shift-0 run
    plain = make_scene(d_over_R=0.3, v=1e-6, slide_distance=2e-6, hold=1.0)
    assert scene_hash(plain) == scene_hash(runs[0])  # shift 0 is the plain scene
    assert scene_hash(_ensemble((0.0, 0.25))) != scene_hash(sc)


def _fake_run(store: SceneStore, name: str, **summary) -> str:
    d = store.root / name
    d.mkdir()
    (d / "history.csv").write_text(f"x_m\n{name}\n")
    (d / "summary.json").write_text(json.dumps({"success": True, **summary}))
    return name


def test_combine_states_the_median_and_keeps_the_runs(tmp_path):
    store = SceneStore(tmp_path)
    sc = _ensemble((0.0, 0.25, 0.5))
    runs = [_fake_run(store, "a", F_peak_N=7.0e-7, x_peak_m=11e-6, fold_before_peak=True,
                      newton_iterations=1000, wall_time_s=100.0),
            _fake_run(store, "b", F_peak_N=6.5e-7, x_peak_m=10e-6, fold_before_peak=True,
                      newton_iterations=1200, wall_time_s=120.0),
            _fake_run(store, "c", F_peak_N=6.0e-7, x_peak_m=12e-6, fold_before_peak=False,
                      newton_iterations=900, wall_time_s=90.0, success=False,
                      message="budget")]
    s = combine(store, sc, runs)
    assert s["F_peak_N"] == pytest.approx(6.5e-7) and s["x_peak_m"] == pytest.approx(11e-6)
    assert s["newton_iterations"] == 3100 and s["wall_time_s"] == pytest.approx(310.0)
    e = s["ensemble"]
    assert e["shifts"] == [0.0, 0.25, 0.5] and e["runs"] == runs
    assert e["F_peak_spread"] == pytest.approx(0.5e-7 / 6.5e-7)
    assert e["x_peak_spread"] == pytest.approx(1e-6 / 11e-6)
    assert e["fold_unanimous"] is False and e["fold_before_peak"] == [True, True, False]
    assert s["fold_before_peak"] is True  # mixed: the representative run's (b, the median)
    assert e["history_of"] == "b"
    assert s["success"] is False and "shift 0.5: budget" in s["message"]
    h = scene_hash(sc)
    assert store.done(h) and (store.path(h) / "history.csv").read_text() == "x_m\nb\n"
    assert store.summary(h)["scene_hash"] == h
    # all folding, two runs: the median is their mean, the fold outcome theirs
    sc2 = _ensemble()
    s2 = combine(store, sc2, runs[:2])
    assert s2["F_peak_N"] == pytest.approx(statistics.mean([7.0e-7, 6.5e-7]))
    assert s2["fold_before_peak"] is True and s2["ensemble"]["fold_unanimous"]
    assert s2["success"] is True and s2["ensemble"]["history_of"] == "a"  # a tie: the first


def test_run_scenes_runs_the_members_and_states_the_ensemble_once(tmp_path):
    sc = _ensemble()
    rep = run_scenes([sc], tmp_path / "store", jobs=2)
    h = scene_hash(sc)
    assert rep.hashes == [h] and not rep.failed and rep.simulated == 1
    store = SceneStore(tmp_path / "store")
    mh = [scene_hash(m) for m in members(sc)]
    assert all(store.done(m) for m in mh)
    s = rep.summaries[h]
    got = [store.summary(m) for m in mh]
    for key in ("F_peak_N", "x_peak_m"):
        assert s[key] == pytest.approx(statistics.median(g[key] for g in got))
    assert s["newton_iterations"] == sum(g["newton_iterations"] for g in got)
    assert s["ensemble"]["runs"] == mh
    assert (store.path(h) / "history.csv").is_file()
    # the two runs differ (another mesh position), so the median is stated, not a copy
    assert got[0]["F_normal_end_of_hold_N"] != got[1]["F_normal_end_of_hold_N"]
    again = run_scenes([sc], tmp_path / "store")
    assert again.simulated == 0 and again.reused == 1
    assert again.summaries[h]["F_peak_N"] == s["F_peak_N"]


def test_auto_takes_an_ensemble_level_where_no_single_run_meets_the_tolerance():
    """Cost order by DOFs × Newton iterations × runs: an ensemble level comes after its
    single-run level and is taken where that one's errors miss the tolerance."""
    def lv(name, h, F, dofs, it, shifts=(), checked=None):
        return L.Level(name=name, surface_element_m=h, rtol=1e-8, classifies_folds=True,
                       errors={"F_peak": F, "x_peak": F, "fold_size_m": None},
                       cost={"dofs": dofs, "newton_iterations": it}, mesh_shifts=shifts,
                       checked=checked or {})
    table = {"fine": lv("fine", 3e-7, 0.11, 8580, 1164),
             "precise": lv("precise", 2.5e-7, 0.047, 10872, 1381, checked={
                 "scenes": 4, "passed": 2, "F_peak_max": 0.078, "x_peak_max": 0.09}),
             "precise_ensemble": lv("precise_ensemble", 2.5e-7, 0.025, 10872, 1381,
                                    (0.0, 0.5), checked={"scenes": 4, "passed": 3,
                                                         "F_peak_max": 0.037,
                                                         "x_peak_max": 0.04}),
             "converged": lv("converged", 2e-7, None, 15372, 1579)}
    assert list(L._cheapest_first(table)) == ["fine", "precise", "converged",
                                              "precise_ensemble"]
    ch = L.choose_level({"F_peak": 0.05}, table=table)
    assert ch.level == "precise_ensemble"
    assert "the median of 2 runs at mesh shifts 0, 0.5" in ch.reason
    assert "precise (F_peak 7.8 % > 5 % on the check scenes)" in ch.reason
    assert L.choose_level({"F_peak": 0.08}, table=table).level == "precise"
    assert table["precise_ensemble"].settings()["mesh_shifts"] == [0.0, 0.5]
    assert "mesh_shifts" not in table["precise"].settings()


def test_an_ensemble_level_of_levels_json_makes_ensemble_scenes():
    ens = [n for n, v in L.levels().items() if v.mesh_shifts]
    if not ens:
        pytest.skip("levels.json has no ensemble level")
    lv = L.levels()[ens[0]]
    sc = make_scene(d_over_R=0.3, level=ens[0])
    assert sc["meta"]["ensemble_shifts"] == list(lv.mesh_shifts)
    assert sc["mesh"]["surface_element"] == lv.surface_element_m
    from afmconfocal.simulate import with_level

    single = with_level(sc, "fast")
    assert not is_ensemble(single) and is_ensemble(with_level(single, ens[0]))


def test_a_pipeline_asking_5_percent_runs_ensembles(tmp_path):
    """``[pipeline] level = "auto"`` with a 5 % F_peak tolerance resolves to the level
    :func:`choose_level` picks; where that is an ensemble level, the sweep's scenes are
    ensemble scenes."""
    from toml_text import toml_text

    from afmconfocal.workflow.pipeline import expand_sweep, load_pipeline

    tol = {"F_peak": 0.05}
    try:
        want = L.choose_level(tol)
    except ValueError:
        pytest.skip("no level of levels.json meets 5 %")
    p = tmp_path / "p.toml"
    p.write_text(toml_text({"pipeline": {"name": "t", "level": "auto", "tolerance": tol}}))
    pl = load_pipeline(p)
    assert pl.level == want.level
    scenes = expand_sweep({"name": "s", "sigma_max": [5e3]}, prony=None, level=pl.level)
    shifts = L.levels()[want.level].mesh_shifts
    assert [sc["meta"].get("ensemble_shifts", []) for sc in scenes] == [list(shifts)]
