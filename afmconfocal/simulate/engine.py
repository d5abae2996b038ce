"""Run scenes through :mod:`fem`: one at a time, in a local process pool, or on Dask.

:func:`run_scenes` skips every scene already in the store, so a rerun (or a
restart after an interruption) simulates only what is missing. An ensemble scene
(:mod:`afmconfocal.simulate.ensemble`) is run as its member runs, side by side with the
other scenes, then stated by their median under its own hash.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path

from afmconfocal.simulate.ensemble import combine, is_ensemble, members
from afmconfocal.simulate.store import SceneStore, scene_hash, write_entry
from afmconfocal.util.procpool import process_pool

__all__ = ["simulate", "run_scenes", "SweepReport", "fem_scene"]


def fem_scene(scene: dict) -> dict:
    """The tables fem reads (``meta`` removed)."""
    return {k: v for k, v in scene.items() if k != "meta"}


def simulate(scene: dict, store_root: str | Path, *, snapshot_interval: float | None = None
             ) -> tuple[str, dict]:
    """Simulate one scene into the store (unless it is there); returns (hash, summary).

    ``snapshot_interval`` (m) applies where the scene's ``[output]`` gives none (default:
    fem's, :mod:`fem.problem.spec`).

    Raises
    ------
    ValueError
        The scene is invalid for fem (the message names the table and key), or one run
        of an ensemble scene failed.
    """
    if is_ensemble(scene):
        hashes = [_simulate(m, store_root, snapshot_interval)[0] for m in members(scene)]
        return scene_hash(scene), combine(SceneStore(store_root), scene, hashes)
    h, summary, _ = _simulate(scene, store_root, snapshot_interval)
    return h, summary


def _simulate(scene: dict, store_root: str | Path, snapshot_interval: float = 1e-6
              ) -> tuple[str, dict, bool]:
    """:func:`simulate`, and whether this call simulated (False: found in the store)."""
    h = scene_hash(scene)
    summary, fresh = SceneStore(store_root).fill(
        h, lambda tmp: _simulate_into(tmp, scene, h, snapshot_interval))
    return h, summary, fresh


def _simulate_into(tmp: Path, scene: dict, h: str, snapshot_interval: float) -> dict:
    from fem.post.output import Recorder, write_outputs
    from fem.problem.scene import Scene, build
    from fem.solve.solver import run

    fs = Scene.from_dict(fem_scene(scene), source=f"scene {h}")
    built = build(fs)
    given = "snapshot_interval" in fs.to_dict().get("output", {})  # the scene's wins
    rec = Recorder(built, None if given else snapshot_interval)
    result = run(built.model, built.path, built.options, on_converged=rec)
    return write_entry(tmp, scene, write_outputs(tmp, built, result, rec), h)


def _simulate_task(args: tuple) -> tuple[str, dict | None, str, bool]:
    scene, root = args
    h = scene_hash(scene)  # valid: run_scenes checked every scene
    try:
        h, s, fresh = _simulate(scene, root)
        return h, s, "", fresh
    except (ValueError, FloatingPointError, ArithmeticError, RuntimeError) as exc:
        return h, None, f"{type(exc).__name__}: {exc}", True


@dataclass
class SweepReport:
    """What :func:`run_scenes` did."""

    hashes: list[str] = field(default_factory=list)
    summaries: dict[str, dict] = field(default_factory=dict)
    simulated: int = 0
    reused: int = 0
    #: scenes that raised, or whose run stopped before the end of its path (hash → message;
    #: a scene fem refuses has the key ``invalid-<index>``)
    failed: dict[str, str] = field(default_factory=dict)
    wall_time_s: float = 0.0


def run_scenes(scenes: Sequence[dict], store_root: str | Path, *, jobs: int = 1,
               scheduler: str | None = None,
               progress: Callable[[int, int], None] | None = None) -> SweepReport:
    """Simulate the scenes not yet in the store.

    Parameters
    ----------
    scenes : sequence of dict
        Scenes (see :mod:`afmconfocal.simulate.scenes`).
    store_root : str or Path
        The result store.
    jobs : int
        Local worker processes (1: in this process).
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:port``); the scenes then run on
        that cluster (``pip install "afmconfocal[dask]"``).
    progress : callable, optional
        ``progress(done, total)`` after each scene.
    """
    t0 = time.perf_counter()
    store = SceneStore(store_root)
    store.clean_stale()  # a killed run's temporary folders
    rep = SweepReport()
    todo: list[dict] = []
    seen: set[str] = set()
    ensembles: dict[str, tuple[dict, list[str]]] = {}  # hash → (scene, its runs' hashes)
    for i, sc in enumerate(scenes):
        try:
            h = scene_hash(sc)
        except ValueError as exc:  # fem refuses the scene: a failure, the others go on
            h = f"invalid-{i}"
            rep.hashes.append(h)
            rep.failed[h] = f"{type(exc).__name__}: {exc}"
            continue
        rep.hashes.append(h)
        if h in seen:
            continue
        seen.add(h)
        if store.done(h):
            rep.reused += 1
            rep.summaries[h] = store.summary(h)
            if rep.summaries[h].get("success") is False:  # reused, and still a failure
                rep.failed[h] = rep.summaries[h].get("message", "stopped early") + " (reused)"
        elif is_ensemble(sc):  # its runs join the queue; the ensemble is stated after them
            runs = members(sc)
            ensembles[h] = (sc, [scene_hash(m) for m in runs])
            for m, mh in zip(runs, ensembles[h][1], strict=True):
                if mh not in seen and not store.done(mh):
                    todo.append(m)
                seen.add(mh)
        else:
            todo.append(sc)
    total = rep.reused + len(todo) + len(ensembles)
    done = rep.reused
    if progress:
        progress(done, total)

    runs_of = {mh for _sc, mhs in ensembles.values() for mh in mhs}
    run_errors: dict[str, str] = {}

    def take(h: str, s: dict | None, err: str, fresh: bool) -> None:
        nonlocal done
        done += 1
        if h in runs_of:  # a run of an ensemble: reported with the ensemble
            if s is None:
                run_errors[h] = err
            if progress:
                progress(done, total)
            return
        if s is None:
            rep.failed[h] = err
        elif not fresh:  # another run on this store finished it meanwhile
            rep.reused += 1
            rep.summaries[h] = s
            if s.get("success") is False:
                rep.failed[h] = s.get("message", "stopped early") + " (reused)"
        else:
            rep.simulated += 1
            rep.summaries[h] = s
            if s.get("success") is False:  # stored (it would stop again), but reported
                rep.failed[h] = s.get("message", "stopped early")
        if progress:
            progress(done, total)

    tasks = [(sc, str(store.root)) for sc in todo]
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise ValueError("a Dask scheduler was given but dask.distributed is not "
                             "installed: pip install 'afmconfocal[dask]'") from None
        with Client(scheduler) as client:
            futures = client.map(_simulate_task, tasks, pure=False)
            for fut in futures:
                take(*fut.result())
    elif jobs > 1 and len(tasks) > 1:
        with process_pool(jobs) as pool:  # Ctrl-C: stop now, not after the queue
            futs = [pool.submit(_simulate_task, t) for t in tasks]
            for fut in as_completed(futs):
                take(*fut.result())
    else:
        for t in tasks:
            take(*_simulate_task(t))
    for h, (sc, mhs) in ensembles.items():
        bad = [run_errors[m] for m in mhs if m in run_errors]
        bad += [f"run {m} did not finish" for m in mhs
                if m not in run_errors and not store.done(m)]
        if bad:
            done += 1
            rep.failed[h] = "ensemble: " + "; ".join(bad)
            if progress:
                progress(done, total)
        else:
            take(h, combine(store, sc, mhs), "", True)
    rep.wall_time_s = time.perf_counter() - t0
    return rep
