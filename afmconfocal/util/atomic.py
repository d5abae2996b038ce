"""Atomic file output: write to a temporary file beside the target, then rename.

A reader never sees a half-written file, and an interrupted write leaves the
previous version intact. Also the checks every command makes on its output before
any work (:func:`check_out_dir`, :func:`check_out_file`) and the lock a run holds
on its output folder (:func:`output_lock`), whose file also marks the folder as an
output, so that finding input files never descends into one (:func:`is_output_dir`).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "check_out_dir", "check_out_file", "is_output_dir", "output_lock",
           "write_bytes", "write_text", "write_with", "LOCK_NAME"]

#: The lock file a run holds in its output folder; it also marks the folder as an output.
LOCK_NAME = ".afmconfocal-output.lock"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; it replaces ``path`` when the block succeeds.

    Parent folders are created. On an exception the temporary file is removed
    and ``path`` is untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | Path, text: str, encoding: str = "utf-8", newline: str | None = None
               ) -> Path:
    """Write ``text`` to ``path`` atomically; returns ``path``."""
    with atomic_path(path) as tmp, open(tmp, "w", encoding=encoding, newline=newline) as fh:
        fh.write(text)
    return Path(path)


def write_with(path: str | Path, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp_path)`` and move the result to ``path`` atomically."""
    with atomic_path(path) as tmp:
        writer(tmp)
    return Path(path)


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p.parent != p:
        p = p.parent
    return p


def check_out_dir(path: str | Path, flag: str = "--out") -> Path:
    """Check, before any work, that ``path`` can be an output folder.

    Raises
    ------
    ValueError
        ``path`` (or a parent) is a file, or the nearest existing parent is not
        writable; the message names the flag and the path.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path}: exists and is not a folder")
    base = _nearest_existing(path)
    if not base.is_dir():
        raise ValueError(f"{flag} {path}: {base} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {path}: {base} is not writable")
    return path


def check_out_file(path: str | Path, flag: str, inputs: Iterable[str | Path] = ()) -> Path:
    """Check, before any work, that ``path`` can be written as an output file.

    Raises
    ------
    ValueError
        ``path`` is a folder, is one of ``inputs`` (it would overwrite its own
        input), or its folder is a file or not writable.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{flag} {path}: is a folder, not a file")
    for src in inputs:
        if Path(src).exists() and path.exists() and os.path.samefile(src, path):
            raise ValueError(f"{flag} {path}: is the input file; refusing to overwrite it")
    base = _nearest_existing(path.parent)
    if not base.is_dir():
        raise ValueError(f"{flag} {path}: {base} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {path}: {base} is not writable")
    return path


def is_output_dir(path: str | Path) -> bool:
    """True when ``path`` is (or was) the output folder of a run (it holds the lock file)."""
    return (Path(path) / LOCK_NAME).is_file()


@contextmanager
def output_lock(folder: str | Path) -> Iterator[Path]:
    """Hold an exclusive lock on output folder ``folder`` while a run writes it.

    The folder is created. The lock (``fcntl.flock`` on ``folder/LOCK_NAME``)
    goes with the process: a killed run leaves no lock behind.

    Raises
    ------
    ValueError
        Another process holds the lock (two runs on one output folder).
    """
    folder = check_out_dir(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fh = open(folder / LOCK_NAME, "a+")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            owner = fh.read().strip() or "another process"
            raise ValueError(f"{folder}: another run ({owner}) is writing this output "
                             "folder; wait for it or choose another --out") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()}\n")
        fh.flush()
        yield folder
    finally:
        fh.close()  # releases the lock
