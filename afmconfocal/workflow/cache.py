"""Analysis results cached by the content of the file analysed.

An entry is a folder ``ROOT/KEY/`` holding ``meta.json`` (JSON values) and ``arrays.npz``
(numeric and string arrays, read without pickle), where ``KEY`` is the SHA-256 of the file's
bytes and of the analysis options. It is written into a temporary folder and renamed into place,
so a reader sees a whole entry or none; a damaged entry counts as absent. A rerun of a batch over
files that did not change reads these instead of analysing again.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["AnalysisCache", "file_digest", "file_key", "fresh", "mark"]

#: The marker file of an output folder written from one key (:func:`mark`, :func:`fresh`).
MARKER = ".source-key"

#: Bumped when an analysis changes what it returns, so that old entries are not reused.
CACHE_VERSION = 1


def file_digest(path: str | Path, chunk: int = 1 << 20) -> str:
    """SHA-256 of the file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def file_key(path: str | Path, options: dict[str, Any]) -> str:
    """SHA-256 of the file's bytes and of ``options`` (JSON values): what an analysis of that
    file with those options is keyed by."""
    opts = json.dumps({"version": CACHE_VERSION, **options}, sort_keys=True, default=str)
    return hashlib.sha256(f"{file_digest(path)}\n{opts}".encode()).hexdigest()


def fresh(folder: str | Path, key: str, required: tuple[Path, ...] = ()) -> bool:
    """Whether ``folder`` was written from ``key`` (:func:`mark`) and still holds ``required``."""
    try:
        written = (Path(folder) / MARKER).read_text(encoding="utf-8").strip()
    except OSError:
        return False
    return written == key and all(Path(f).is_file() for f in required)


def mark(folder: str | Path, key: str) -> None:
    """Record that ``folder``'s outputs were written from ``key`` (after they all were)."""
    from afmconfocal.util.atomic import write_text

    write_text(Path(folder) / MARKER, key + "\n")


class AnalysisCache:
    """Entries of analysis results under ``root``, keyed by file content and options.

    Parameters
    ----------
    root : str or Path
        The cache folder (created on the first write).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def key(self, path: str | Path, options: dict[str, Any]) -> str:
        """The key of ``path`` analysed with ``options`` (JSON values): :func:`file_key`."""
        return file_key(path, options)

    def get(self, key: str) -> tuple[dict[str, Any], dict[str, np.ndarray]] | None:
        """``(meta, arrays)`` of an entry, or None when absent or unreadable."""
        folder = self.root / key
        try:
            meta = json.loads((folder / "meta.json").read_text(encoding="utf-8"))
            with np.load(folder / "arrays.npz", allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError):
            return None
        return meta, arrays

    def put(self, key: str, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Store an entry (atomically; an existing entry of the same key is kept)."""
        self.root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=self.root))
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o777 & ~mask)  # mkdtemp makes it 0700 whatever the umask
        try:
            (tmp / "meta.json").write_text(json.dumps(meta), encoding="utf-8")
            np.savez(tmp / "arrays.npz", **arrays)
            try:
                os.rename(tmp, self.root / key)
            except OSError:  # another run stored it first: same key, same content
                pass
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
