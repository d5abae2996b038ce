"""Ctrl-C or SIGKILL of ``afmconfocal run``, then a rerun: every scene finished exactly once,
none stored as a failure that was not one, no stale temporary folder, the report complete
(issue 20, acceptance)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PIPELINE = """
[pipeline]
name = "killed"
level = "fast"
jobs = 1

[[sweep]]
name = "depths"
d_over_R = [0.2, 0.3, 0.4]
v = [1e-6]
slide_distance = 2e-6
"""


def _start(pipe: Path, out: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen([sys.executable, "-m", "afmconfocal", "run", str(pipe), "--out",
                             str(out), "--quiet"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for(cond, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    t0 = time.perf_counter()
    while not cond():
        if proc.poll() is not None:
            pytest.fail(f"run ended before the signal: {proc.communicate()}")
        if time.perf_counter() - t0 > timeout:
            proc.kill()
            pytest.fail("timed out waiting for the run")
        time.sleep(0.02)


def _finished(store: Path) -> list[Path]:
    return [p for p in store.glob("*/summary.json") if not p.parent.name.startswith(".")] \
        if store.is_dir() else []


def test_ctrl_c_then_sigkill_then_rerun(tmp_path):
    pipe = tmp_path / "p.toml"
    pipe.write_text(PIPELINE)
    out = tmp_path / "out"
    store = out / "store"
    # Ctrl-C while the second scene runs
    proc = _start(pipe, out)
    _wait_for(lambda: len(_finished(store)) >= 1 and list(store.glob(".tmp-*")), proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    assert not list(store.glob(".tmp-*"))
    n_after_int = len(_finished(store))
    assert n_after_int in (1, 2)
    for s in _finished(store):
        assert json.loads(s.read_text())["success"] is True  # nothing stored as a failure
    # SIGKILL while the next scene runs: its temporary folder stays behind
    proc = _start(pipe, out)
    _wait_for(lambda: any(p.is_dir() for p in store.glob(".tmp-*")), proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert list(store.glob(".tmp-*"))
    # the rerun: each scene finished exactly once, the leftover cleaned, the report written
    before = {s.parent.name: s.stat().st_mtime_ns for s in _finished(store)}
    proc = _start(pipe, out)
    so, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    m = re.search(r"scenes: (\d+) simulated, (\d+) reused, 0 failed", so)
    assert m, so
    assert int(m.group(2)) == len(before) and int(m.group(1)) + int(m.group(2)) == 3
    assert len(_finished(store)) == 3 and not list(store.glob(".tmp-*"))
    for h, t in before.items():  # nothing finished was redone
        assert (store / h / "summary.json").stat().st_mtime_ns == t
    for s in _finished(store):
        assert json.loads(s.read_text())["success"] is True
    assert (out / "report" / "index.html").is_file()


def test_ctrl_c_with_worker_processes_stops_at_once(tmp_path):
    """jobs = 2 and SIGINT to the main process only: the run ends within seconds (before:
    the pool ran every queued scene first); the rerun finishes each scene once and
    removes the terminated workers' temporary folders."""
    pipe = tmp_path / "p.toml"
    pipe.write_text(PIPELINE.replace("jobs = 1", "jobs = 2")
                    .replace("[0.2, 0.3, 0.4]", "[0.15, 0.2, 0.25, 0.3, 0.35, 0.4]"))
    out = tmp_path / "out"
    store = out / "store"
    proc = _start(pipe, out)
    _wait_for(lambda: len(_finished(store)) >= 1, proc)
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and time.perf_counter() - t0 < 15, err
    n = len(_finished(store))
    assert n < 6
    proc = _start(pipe, out)
    so, err = proc.communicate(timeout=400)
    assert proc.returncode == 0, err
    m = re.search(r"scenes: (\d+) simulated, (\d+) reused, 0 failed", so)
    assert m and int(m.group(2)) == n and int(m.group(1)) == 6 - n, so
    assert not list(store.glob(".tmp-*"))
