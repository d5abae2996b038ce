"""The JPK zip container: layouts, headers and shared-data links.

Two layouts: *single* (``segments/<s>/…``: ``.jpk-force``, ``.jpk-qi-series``)
and *indexed* (``index/<i>/segments/<s>/…``: ``.jpk-force-map``,
``.jpk-qi-data``). Opening an archive reads only the zip directory, the
top-level header and the shared-data header; curve and segment headers are
parsed when a curve is built.
"""

from __future__ import annotations

import struct
import warnings
import zipfile
import zlib
from pathlib import Path

from afmconfocal.io import limits
from afmconfocal.io.errors import (
    CorruptFileError,
    HeaderMismatchWarning,
    SizeLimitError,
    UnknownFormatError,
)
from afmconfocal.io.jpk.zipdir import FastZip
from afmconfocal.io.properties import parse_properties

__all__ = ["JPKArchive", "FORMAT_BY_TYPE", "ZIP_ERRORS"]

#: Errors the zip and decompression layers raise on damaged input.
ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError,
              ValueError, RuntimeError, IndexError, KeyError, UnicodeDecodeError, struct.error,
              OverflowError, MemoryError)


#: Registry format name for each top-level ``type`` of a JPK header.
FORMAT_BY_TYPE = {
    "force-scan-series": "jpk-force",
    "force-scan-map": "jpk-force-map",
    "quantitative-imaging-map": "jpk-qi-data",
    "quantitative-imaging-series": "jpk-qi-series",
}


def _int_or_none(text: str) -> int | None:
    return int(text) if text.isdigit() else None


class JPKArchive:
    """An open JPK zip file.

    Parameters
    ----------
    path : str or Path
        The file.

    Raises
    ------
    CorruptFileError
        Not a readable zip, or ``header.properties`` missing or damaged.
    UnknownFormatError
        A zip that is not a JPK force file.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        try:
            try:
                self._zip: FastZip | zipfile.ZipFile = FastZip(self.path)
            except zipfile.BadZipFile:  # unusual structure: the standard library decides
                self._zip = zipfile.ZipFile(self.path)
            names = self._zip.namelist()
        except ZIP_ERRORS as exc:
            raise CorruptFileError(f"not a readable zip archive ({exc})", path=self.path) from None
        self._names = set(names)
        if "header.properties" not in self._names:
            raise UnknownFormatError(
                "zip archive without 'header.properties': not a JPK force file", path=self.path)
        self.header = self.properties("header.properties")
        self.type = self.header.get("type", "")
        if self.type not in FORMAT_BY_TYPE and "jpk-data-file" not in self.header:
            raise UnknownFormatError(
                f"zip archive whose header has type {self.type!r}: not a JPK force file",
                path=self.path)
        # group entries: index folder -> segment folder -> set of entry names
        tree: dict[int | None, dict[int, list[str]]] = {}
        indexed = False
        for name in names:
            parts = name.split("/")
            if parts[0] == "index" and len(parts) >= 4 and parts[2] == "segments":
                idx = _int_or_none(parts[1])
                seg = _int_or_none(parts[3])
                if idx is None or seg is None:
                    continue
                indexed = True
                tree.setdefault(idx, {}).setdefault(seg, []).append(name)
            elif parts[0] == "index" and len(parts) >= 3:
                idx = _int_or_none(parts[1])
                if idx is not None:
                    indexed = True
                    tree.setdefault(idx, {})
            elif parts[0] == "segments" and len(parts) >= 3:
                seg = _int_or_none(parts[1])
                if seg is not None:
                    tree.setdefault(None, {}).setdefault(seg, []).append(name)
        self.layout = "indexed" if indexed else "single"
        if indexed:
            tree.pop(None, None)
            stray = sorted(i for i, segs in tree.items()
                           if not segs and f"index/{i}/header.properties" not in self._names)
            if stray and len(stray) < len(tree):  # members of no curve: not a curve each
                warnings.warn(f"{self.path}: index/{stray[0]}/ holds neither a curve header "
                              f"nor segments; ignored ({len(stray)} such folder(s))",
                              HeaderMismatchWarning, stacklevel=2)
                for i in stray:
                    del tree[i]
        self._tree = tree
        #: Sorted curve folders (``[None]`` for the single layout).
        self.index_folders: list[int | None] = (
            sorted(k for k in tree if k is not None) if indexed else [None])
        self.format = FORMAT_BY_TYPE.get(self.type, "jpk-force")
        self.shared: dict[str, str] = (
            self.properties("shared-data/header.properties")
            if "shared-data/header.properties" in self._names else {})
        self._links = self._index_links(self.shared)

    # -- reading -----------------------------------------------------------------
    def has(self, name: str) -> bool:
        """True when the archive holds entry ``name``."""
        return name in self._names

    def _sizes(self, name: str) -> tuple[int, int, int]:
        if isinstance(self._zip, FastZip):
            return self._zip.sizes(name)
        info = self._zip.getinfo(name)
        return info.compress_size, info.file_size, info.compress_type

    def read(self, name: str, *, channel: str | None = None, segment: int | None = None) -> bytes:
        """Bytes of entry ``name``; :class:`CorruptFileError` on damage.

        The inflated size is checked before inflating: against the member's declared
        size (never inflated beyond it), against what deflate can give from the
        compressed bytes, and against the ``member_bytes`` cap
        (:mod:`afmconfocal.io.limits`); :class:`SizeLimitError` when it is too large.
        """
        try:
            csize, usize, method = self._sizes(name)
        except ZIP_ERRORS as exc:
            raise CorruptFileError(f"cannot read {name!r} ({type(exc).__name__}: {exc})",
                                   path=self.path, channel=channel, segment=segment) from None
        if usize > limits.cap("member_bytes"):
            raise SizeLimitError(f"{name!r} declares {usize:,} bytes inflated "
                                 + limits.hint("member_bytes"), path=self.path,
                                 channel=channel, segment=segment)
        if method == zipfile.ZIP_DEFLATED and usize > limits.MAX_RATIO * csize + 1024:
            raise SizeLimitError(f"{name!r} declares {usize:,} bytes from {csize:,} compressed: "
                                 "more than deflate can give", path=self.path, channel=channel,
                                 segment=segment)
        try:
            return self._zip.read(name)
        except ZIP_ERRORS as exc:
            raise CorruptFileError(f"cannot read {name!r} ({type(exc).__name__}: {exc})",
                                   path=self.path, channel=channel, segment=segment) from None

    def properties(self, name: str, *, segment: int | None = None) -> dict[str, str]:
        """Parsed properties of entry ``name``."""
        data = self.read(name, segment=segment)
        try:
            return parse_properties(data)
        except ValueError as exc:
            raise CorruptFileError(f"{name}: {exc}", path=self.path, segment=segment) from None

    def close(self) -> None:
        """Close the zip file."""
        self._zip.close()

    # -- structure ---------------------------------------------------------------
    def prefix(self, folder: int | None) -> str:
        """Entry prefix of a curve folder (``""`` or ``"index/<i>/"``)."""
        return "" if folder is None else f"index/{folder}/"

    def segment_folders(self, folder: int | None) -> list[int]:
        """Sorted segment folders of a curve (the folders are trusted, not header counts)."""
        return sorted(self._tree.get(folder, {}))

    def segment_entries(self, folder: int | None, segment: int) -> list[str]:
        """Entry names inside one segment folder."""
        return self._tree.get(folder, {}).get(segment, [])

    # -- shared-data links -------------------------------------------------------
    @staticmethod
    def _index_links(shared: dict[str, str]) -> dict[str, dict[str, dict[str, str]]]:
        links: dict[str, dict[str, dict[str, str]]] = {}
        for key, value in shared.items():
            linker, _, rest = key.partition(".")
            number, _, tail = rest.partition(".")
            if tail and number.isdigit():
                links.setdefault(linker, {}).setdefault(number, {})[tail] = value
        return links

    def resolve_links(self, props: dict[str, str]) -> dict[str, str]:
        """Expand ``<prefix>.<linker>.*=N`` keys with the shared ``<linker>.N.*`` block.

        The segment's own keys win over linked ones.
        """
        out: dict[str, str] | None = None
        for key, number in props.items():
            if not key.endswith(".*"):
                continue
            head = key[:-2]
            prefix, _, linker = head.rpartition(".")
            block = self._links.get(linker, {}).get(number.strip())
            if block is None:
                continue
            if out is None:
                out = {}
            p = prefix + "."
            for tail, value in block.items():
                out[p + tail] = value
        if out is None:
            return props
        out.update(props)
        return out


