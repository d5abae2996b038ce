"""Scene hashing, the result store, resumable sweeps, and the Dask engine."""

from __future__ import annotations

import numpy as np
import pytest

from afmconfocal.simulate import Effects, make_scene, run_scenes, scene_hash
from afmconfocal.simulate import engine as engine_module
from afmconfocal.simulate.store import SceneStore


def _scenes(n=3):
    # coarse, short scenes: ~1 s each
    return [make_scene(d_over_R=dr, v=1e-6, slide_distance=2e-6, hold=1.0,
                       name=f"dR{dr}") for dr in (0.2, 0.3, 0.4)[:n]]


def test_hash_ignores_meta_and_sees_physics():
    a = make_scene(d_over_R=0.4, v=1e-6, name="a")
    b = make_scene(d_over_R=0.4, v=1e-6, name="b")
    c = make_scene(d_over_R=0.4, v=2e-6)
    assert scene_hash(a) == scene_hash(b) != scene_hash(c)
    d = make_scene(d_over_R=0.4, v=1e-6, level="standard")
    assert scene_hash(d) != scene_hash(a)
    e = make_scene(d_over_R=0.4, v=1e-6, effects=Effects(sigma_max=5.5e3))
    assert e["interface"]["sigma_max"] == 5.5e3 and "adhesion" in e["meta"]["effects"]
    assert e["meta"]["W_ad_J_m2"] == pytest.approx(5.5e3 * 2e-6 / 2)
    with pytest.raises(ValueError, match="accuracy level"):
        make_scene(d_over_R=0.4, v=1e-6, level="sloppy")


def test_rerun_reuses_everything(tmp_path):
    scenes = _scenes()
    first = run_scenes(scenes, tmp_path / "store")
    assert first.simulated == 3 and first.reused == 0 and not first.failed
    again = run_scenes(scenes, tmp_path / "store")
    assert again.simulated == 0 and again.reused == 3
    for h in first.hashes:
        assert again.summaries[h]["F_normal_end_of_hold_N"] == \
            first.summaries[h]["F_normal_end_of_hold_N"]
    # the normal force grows with depth
    fn = [first.summaries[h]["F_normal_end_of_hold_N"] for h in first.hashes]
    assert np.all(np.diff(fn) > 0)


def test_interrupted_sweep_resumes(tmp_path, monkeypatch):
    scenes = _scenes()
    real = engine_module._simulate
    calls = []

    def dies_on_second(scene, root, *a, **kw):
        calls.append(scene_hash(scene))
        if len(calls) == 2:
            raise KeyboardInterrupt  # the sweep is killed while the 2nd scene runs
        return real(scene, root, *a, **kw)

    monkeypatch.setattr(engine_module, "_simulate", dies_on_second)
    with pytest.raises(KeyboardInterrupt):
        run_scenes(scenes, tmp_path / "store")
    monkeypatch.setattr(engine_module, "_simulate", real)
    store = SceneStore(tmp_path / "store")
    assert store.hashes() == [calls[0]]          # the finished scene survived
    done_before = (store.path(calls[0]) / "summary.json").stat().st_mtime_ns
    rep = run_scenes(scenes, tmp_path / "store")
    assert rep.reused == 1 and rep.simulated == 2  # nothing finished is redone
    assert (store.path(calls[0]) / "summary.json").stat().st_mtime_ns == done_before
    assert sorted(store.hashes()) == sorted(rep.hashes)


def test_process_pool_and_dask_agree(tmp_path):
    distributed = pytest.importorskip("dask.distributed",
                                      reason="dask[distributed] (test extra) not installed")
    scenes = _scenes(2)
    pool = run_scenes(scenes, tmp_path / "pool", jobs=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        dask = run_scenes(scenes, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert dask.simulated == 2 and not dask.failed
    for h in pool.hashes:
        for key in ("F_normal_end_of_hold_N", "F_peak_N", "increments"):
            assert dask.summaries[h][key] == pool.summaries[h][key]


def test_a_reused_failed_scene_is_still_reported_failed(tmp_path):
    """A scene that stopped early is stored (it would stop again) and reported failed,
    also when a rerun reuses it instead of simulating it."""
    bad = make_scene(d_over_R=0.4, v=1e-6, slide_distance=2e-6, hold=1.0, name="bad")
    bad["solver"].update(max_iterations=1, min_increment=0.01)  # no increment can converge
    first = run_scenes([bad], tmp_path / "store")
    h = scene_hash(bad)
    assert first.simulated == 1 and h in first.failed
    assert first.summaries[h]["success"] is False
    again = run_scenes([bad], tmp_path / "store")
    assert again.simulated == 0 and again.reused == 1
    assert again.failed[h].endswith("(reused)") and "stopped" in again.failed[h]
