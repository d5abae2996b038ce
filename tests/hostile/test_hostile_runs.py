"""Hostile input, runs and outputs: a signal is never a result, outputs are committed in
one step and follow the umask, stale temporary folders go, two runs on one output folder
do not both work, and ``--out`` is checked before any work (issue 20)."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from pathlib import Path

import pytest

from afmconfocal.cli import main as cli_main
from afmconfocal.simulate import make_scene, run_scenes, scene_hash
from afmconfocal.simulate.store import SceneStore
from afmconfocal.util.atomic import LOCK_NAME, output_lock
from fem.apps.cli import main as fem_main

QUICK = Path(__file__).resolve().parents[2] / "fem" / "scenes" / "quick.toml"


def _scene(dr=0.2):
    # coarse and short: ~1 s
    return make_scene(d_over_R=dr, v=1e-6, slide_distance=2e-6, hold=1.0, name=f"dR{dr}")


@pytest.fixture
def umask022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def test_ctrl_c_in_the_solver_is_not_stored_and_a_rerun_simulates(tmp_path, monkeypatch):
    """Ctrl-C inside fem's Newton loop propagates: nothing is stored, no temporary folder
    stays, and the rerun simulates the scene (before: stored as 'interrupted at t=...')."""
    from fem.post import output

    real = output.Recorder.__call__
    calls = []

    def interrupted(self, t, u, iterations):
        calls.append(t)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, t, u, iterations)

    monkeypatch.setattr(output.Recorder, "__call__", interrupted)
    root = tmp_path / "store"
    with pytest.raises(KeyboardInterrupt):
        run_scenes([_scene()], root)
    store = SceneStore(root)
    assert store.hashes() == []
    assert not list(root.glob(".tmp-*"))
    monkeypatch.setattr(output.Recorder, "__call__", real)
    rep = run_scenes([_scene()], root)
    assert rep.simulated == 1 and rep.reused == 0 and not rep.failed
    assert store.summary(rep.hashes[0])["success"] is True


def test_stale_tmp_folders_cleaned_unless_locked(tmp_path):
    root = tmp_path / "store"
    store = SceneStore(root)
    stale = root / ".tmp-0123456789abcdef-999999"  # a SIGKILLed run's leftover
    (stale / "half").mkdir(parents=True)
    live = root / ".tmp-fedcba9876543210-1"  # a live run simulating that scene
    live.mkdir()
    with store.lock("fedcba9876543210"):
        removed = store.clean_stale()
    assert removed == [stale] and not stale.exists() and live.is_dir()


def _run_in_child(root: str, q) -> None:
    rep = run_scenes([_scene(0.2), _scene(0.3)], root)
    q.put((rep.simulated, rep.reused))


def test_two_runs_on_one_store_simulate_each_scene_once(tmp_path):
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    procs = [ctx.Process(target=_run_in_child, args=(str(tmp_path / "store"), q))
             for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=240)
        assert p.exitcode == 0
    counts = [q.get(timeout=5) for _ in procs]
    assert sum(c[0] for c in counts) == 2  # each scene once, whichever run took it
    assert sum(c[1] for c in counts) == 2  # and the other run reused it
    assert len(SceneStore(tmp_path / "store").hashes()) == 2


def test_output_lock_refuses_a_second_run(tmp_path):
    with output_lock(tmp_path / "out"):
        with pytest.raises(ValueError, match="another run .*pid"):
            with output_lock(tmp_path / "out"):
                pass
    with output_lock(tmp_path / "out"):  # released with the first run
        pass
    assert (tmp_path / "out" / LOCK_NAME).is_file()


def test_store_outputs_follow_the_umask(tmp_path, umask022):
    rep = run_scenes([_scene()], tmp_path / "store")
    run = SceneStore(tmp_path / "store").path(rep.hashes[0])
    for name in ("result.h5", "history.csv", "summary.json", "scene.json"):
        assert (run / name).stat().st_mode & 0o777 == 0o644, name


def _quick_scene(tmp_path: Path, extra: str = "") -> Path:
    scene = tmp_path / "scene.toml"
    scene.write_text(QUICK.read_text().replace("slide_distance = 4e-6", "slide_distance = 1e-6")
                     + extra)
    return scene


def test_fem_run_out_existing_file_fails_before_simulating(tmp_path, monkeypatch, capsys):
    import fem.solve.solver

    def no_run(*a, **k):
        raise AssertionError("simulated although --out is unusable")

    monkeypatch.setattr(fem.solve.solver, "run", no_run)
    target = tmp_path / "taken"
    target.write_text("not a folder")
    assert fem_main(["run", str(_quick_scene(tmp_path)), "--out", str(target), "--quiet"]) == 2
    assert "--out" in capsys.readouterr().err and target.read_text() == "not a folder"


def test_fem_wall_time_stop_exits_1_and_a_failed_write_keeps_old_outputs(
        tmp_path, monkeypatch, umask022):
    """max_wall_time = 1e-9 s stops after the first increment: exit 1 as ``fem run --help``
    says (before: 0). Then a run whose result.h5 cannot be written leaves the previous
    three outputs as they were (one commit step) and no temporary folder."""
    scene = _quick_scene(tmp_path, "\n[solver]\nmax_wall_time = 1e-9\n")
    out = tmp_path / "out"
    (out / ".fem-outputs-999999999-abc").mkdir(parents=True)  # a killed run's leftover
    assert fem_main(["run", str(scene), "--out", str(out), "--quiet"]) == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["success"] is False and "wall-time budget" in s["message"]
    assert s["increments"] == 1
    assert not (out / ".fem-outputs-999999999-abc").exists()
    assert (out / "result.h5").stat().st_mode & 0o777 == 0o644
    before = {n: (out / n).read_bytes() for n in ("summary.json", "history.csv", "result.h5")}

    import h5py

    def broken(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(h5py, "File", broken)
    time.sleep(0.01)
    assert fem_main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
    assert {n: (out / n).read_bytes() for n in before} == before
    assert sorted(p.name for p in out.iterdir()) == sorted(before)


@pytest.mark.parametrize("argv", [
    ["batch", "{data}", "--out", "{file}", "--quiet"],
    ["confocal", "{stack}", "--out", "{file}", "--quiet"],
])
def test_out_existing_file_is_an_early_error(tmp_path, argv, capsys, monkeypatch):
    import afmconfocal.confocal.pipeline as cp

    def no_analysis(*a, **k):
        raise AssertionError("analysed although --out is unusable")

    monkeypatch.setattr(cp, "analyse_record", no_analysis)
    sample = Path(__file__).resolve().parents[2] / "sample_data"
    target = tmp_path / "taken"
    target.write_text("x")
    args = [a.format(data=sample / "indentation_hertz.jpk-force", file=target,
                     stack=sample / "confocal_folding.tif") for a in argv]
    assert cli_main(args) == 2
    err = capsys.readouterr().err
    assert "--out" in err and str(target) in err
    assert not (tmp_path / "taken.csv").exists()


def test_out_inside_the_data_folder_is_not_analysed(tmp_path):
    """A batch's (or a pipeline's) --out inside the data folder is skipped by discovery,
    whatever its name (before: the store's result.h5 were read as confocal stacks)."""
    from afmconfocal.workflow.batch import find_files

    sample = Path(__file__).resolve().parents[2] / "sample_data"
    data = tmp_path / "data"
    data.mkdir()
    (data / "x.jpk-force").write_bytes((sample / "indentation_hertz.jpk-force").read_bytes())
    with output_lock(data / "results"):
        (data / "results" / "store" / "abc").mkdir(parents=True)
        (data / "results" / "store" / "abc" / "result.h5").write_bytes(b"\x89HDF\r\n")
    skipped = []
    assert find_files(data, skipped) == [data / "x.jpk-force"]
    assert skipped == [data / "results"]


def test_batch_plot_names_are_unique(tmp_path):
    from afmconfocal.workflow.batch import _plot_stems

    files = [tmp_path / "a" / "x.jpk-force", tmp_path / "a__x.jpk-force",
             tmp_path / "b.jpk-force"]
    stems = _plot_stems(files, tmp_path)
    assert len(set(stems.values())) == 3
    assert stems[tmp_path / "b.jpk-force"] == "b.jpk-force"  # no collision: unchanged


def test_prony_refuses_to_overwrite_its_input(tmp_path, capsys):
    sample = Path(__file__).resolve().parents[2] / "sample_data" / "rheology_sylgard60.tsv"
    t = tmp_path / "t.tsv"
    t.write_bytes(sample.read_bytes())
    assert cli_main(["prony", "fit", str(t), "--csv", str(t)]) == 2
    assert "input" in capsys.readouterr().err
    assert t.read_bytes() == sample.read_bytes()


@pytest.mark.parametrize("flag,value,words", [
    ("--radius", "8.5", ["--radius", "e-6"]),
    ("--pixel-size-x", "-1e-7", ["--pixel-size-x", "> 0"]),
    ("--pixel-size-z", "0", ["--pixel-size-z", "> 0"]),
])
def test_confocal_flags_named(tmp_path, capsys, flag, value, words):
    sample = Path(__file__).resolve().parents[2] / "sample_data" / "confocal_folding.tif"
    rc = cli_main(["confocal", str(sample), "--out", str(tmp_path / "o"), f"{flag}={value}",
                   "--quiet", "--no-overlay"])
    err = capsys.readouterr().err
    assert rc == 2 and all(w in err for w in words), err
    assert not (tmp_path / "o").exists()


def test_batch_negative_radius_exits_2(tmp_path, capsys):
    sample = Path(__file__).resolve().parents[2] / "sample_data" / "indentation_hertz.jpk-force"
    assert cli_main(["batch", str(sample), "--out", str(tmp_path / "o"), "--radius", "-1",
                     "--quiet"]) == 2
    assert "radius" in capsys.readouterr().err


def test_scene_hash_is_stable_for_the_lock_names():
    assert len(scene_hash(_scene())) == 16


def test_synth_and_prony_show_check_their_outputs_first(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("x")
    assert cli_main(["synth", "--out", str(taken), "--only", "rheology"]) == 2
    assert "--out" in capsys.readouterr().err and taken.read_text() == "x"
    fit = tmp_path / "fit.json"
    fit.write_text(json.dumps({"G_inf_Pa": 1.0, "modes": []}))
    assert cli_main(["prony", "show", str(fit), "--plot", str(fit)]) == 2
    assert "input" in capsys.readouterr().err


def test_confocal_analysis_failure_is_one_line(tmp_path, capsys, monkeypatch):
    import afmconfocal.confocal.pipeline as cp

    def broken(*a, **k):
        raise IndexError("index 300 is out of bounds for axis 1 with size 256")

    monkeypatch.setattr(cp, "analyse_record", broken)
    sample = Path(__file__).resolve().parents[2] / "sample_data" / "confocal_folding.tif"
    assert cli_main(["confocal", str(sample), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(sample) in err and "IndexError" in err and "Traceback" not in err


def test_ctrl_c_in_a_pipeline_step_stops_the_pipeline(tmp_path, monkeypatch):
    """Ctrl-C inside a pipeline step (the Prony fit here) stops the pipeline, instead of
    counting as a failed step after which the pipeline goes on; the CLI exits 130."""
    import afmconfocal.rheology.workflow as workflow
    from afmconfocal.workflow.pipeline import run_pipeline

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(workflow, "fit_prony", interrupted)
    sample = Path(__file__).resolve().parents[2] / "sample_data" / "rheology_sylgard60.tsv"
    pipe = tmp_path / "p.toml"
    pipe.write_text(f'[pipeline]\nname = "x"\nrheology = "{sample}"\n')
    with pytest.raises(KeyboardInterrupt):
        run_pipeline(pipe, tmp_path / "out", progress=False)
    assert cli_main(["run", str(pipe), "--out", str(tmp_path / "out"), "--quiet"]) == 130
