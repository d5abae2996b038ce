"""Simulation results stored by a hash of their scene: a rerun simulates only new scenes.

``store/<hash>/`` holds ``scene.json``, and fem's ``summary.json``, ``history.csv``
and ``result.h5``. A run writes into a temporary folder that is renamed into
place when it has finished, so an interrupted run leaves nothing half written,
and a finished one is never lost or redone. A run holds a lock on its scene
(``.locks/<hash>``, ``fcntl.flock``) while it simulates: two runs on one store
never simulate one scene twice, and a temporary folder whose scene is not locked
is a killed run's leftover, removed by :meth:`SceneStore.clean_stale`.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["scene_hash", "SceneStore", "canonical"]

#: Bumped when a change of fem or of the scene mapping invalidates stored results.
STORE_VERSION = 1


def canonical(scene: dict) -> str:
    """Canonical JSON of the physics of a scene: its validated fem tables
    (:meth:`fem.problem.spec.SceneSpec.to_dict`: the given keys as written, so a scene hashes as
    it did before typed specs; ``meta`` excluded, keys sorted).

    Raises
    ------
    fem.problem.spec.SceneError
        The scene is not valid for fem (naming the table and key).
    """
    from fem.problem.spec import SceneSpec

    physics = SceneSpec.from_dict({k: v for k, v in scene.items() if k != "meta"},
                                  source=f"scene {scene.get('meta', {}).get('name', '')}"
                                  .strip()).to_dict()
    return json.dumps(physics, sort_keys=True, separators=(",", ":"), default=str)


def scene_hash(scene: dict) -> str:
    """16-hex-digit hash of a scene's physics (and the store version; for an ensemble
    scene, ``meta.ensemble_shifts``, the mesh shifts its runs are the median of); raises
    :class:`fem.problem.spec.SceneError` for a scene fem would refuse."""
    text = f"{STORE_VERSION}:{canonical(scene)}"
    shifts = scene.get("meta", {}).get("ensemble_shifts")
    if shifts:
        text += ":ensemble:" + ",".join(f"{float(x):.12g}" for x in shifts)
    prony = scene.get("material", {}).get("prony")
    if prony and Path(prony).is_file():  # the fit's content, not its path, counts
        text += hashlib.sha256(Path(prony).read_bytes()).hexdigest()
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class SceneStore:
    """A folder of finished simulations, one sub-folder per scene hash."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)

    def path(self, h: str) -> Path:
        return self.root / h

    def done(self, h: str) -> bool:
        """True when the scene has a finished result."""
        return (self.root / h / "summary.json").is_file()

    def summary(self, h: str) -> dict:
        return json.loads((self.root / h / "summary.json").read_text())

    def scene(self, h: str) -> dict:
        return json.loads((self.root / h / "scene.json").read_text())

    @contextmanager
    def lock(self, h: str, *, blocking: bool = True) -> Iterator[bool]:
        """Hold the lock of scene ``h`` (exclusive, across processes) for the block.

        Yields True when the lock is held; with ``blocking=False`` yields False
        at once (and holds nothing) when another process holds it.
        """
        d = self.root / ".locks"
        d.mkdir(exist_ok=True)
        with open(d / h, "a") as fh:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
            except BlockingIOError:
                yield False
                return
            try:
                yield True
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)

    def clean_stale(self) -> list[Path]:
        """Remove the temporary folders of killed runs (those whose scene nobody locks)."""
        removed = []
        for p in self.root.glob(".tmp-*"):
            parts = p.name.split("-")
            if len(parts) < 3 or not p.is_dir():
                continue
            with self.lock(parts[1], blocking=False) as free:
                if free:
                    shutil.rmtree(p, ignore_errors=True)
                    removed.append(p)
        return removed

    def tmpdir(self, h: str) -> Path:
        """A fresh temporary folder for a run of ``h`` (inside the store, same disk)."""
        p = self.root / f".tmp-{h}-{os.getpid()}"
        if p.exists():
            shutil.rmtree(p)
        p.mkdir(parents=True)
        return p

    def commit(self, h: str, tmp: Path) -> Path:
        """Move a finished run into place (atomic rename)."""
        dest = self.root / h
        if dest.exists():  # another worker finished it first: keep that one
            shutil.rmtree(tmp, ignore_errors=True)
            return dest
        os.replace(tmp, dest)
        return dest

    def fill(self, h: str, write: Callable[[Path], dict]) -> tuple[dict, bool]:
        """The summary of ``h``: the stored one, or the one ``write(tmp)`` returns after
        writing the entry into a fresh temporary folder, which is then moved into place
        (under the scene's lock: another run writing ``h`` is waited for and reused; on an
        error or a signal nothing half written is kept). Returns (summary, written now)."""
        if self.done(h):
            return self.summary(h), False
        with self.lock(h):
            if self.done(h):
                return self.summary(h), False
            tmp = self.tmpdir(h)
            try:
                summary = write(tmp)
                self.commit(h, tmp)
            except BaseException:
                shutil.rmtree(tmp, ignore_errors=True)
                raise
        return summary, True

    def hashes(self) -> list[str]:
        return sorted(p.name for p in self.root.iterdir() if p.is_dir()
                      and not p.name.startswith(".") and self.done(p.name))


def write_entry(tmp: Path, scene: dict, summary: dict, h: str) -> dict:
    """Write ``scene.json`` and then ``summary.json`` (which marks a finished entry, so it
    comes last) of scene ``h`` into ``tmp``; ``summary`` gains ``scene_hash`` and ``meta``."""
    (tmp / "scene.json").write_text(json.dumps(scene, indent=1, sort_keys=True,
                                               default=str) + "\n")
    summary["scene_hash"] = h
    summary["meta"] = scene.get("meta", {})
    (tmp / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary
