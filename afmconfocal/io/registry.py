"""The one registry of instrument file formats (force curves and confocal stacks), by content.

Each :class:`FormatSpec` names a format, what it holds (``kind``: ``"curves"`` or ``"stack"``),
the suffixes it usually carries, a ``detect(head)`` predicate over the first bytes of the file
and the reader that loads it. :func:`detect_format` recognises a file by content (the suffix
only shapes the error message); :func:`find_instrument_files` is the one discovery of a lab
folder, used by the batch and the pipeline. No other module keeps a list of suffixes.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from afmconfocal.io.errors import LoaderError, UnknownFormatError

__all__ = ["FormatSpec", "FORMATS", "KINDS", "REFERENCE_TAG", "detect_format",
           "find_instrument_files", "formats", "reference_stack", "sniff"]

#: What a format holds: force curves (:func:`afmconfocal.load`) or a confocal stack
#: (:func:`afmconfocal.io.load_stack`).
KINDS = ("curves", "stack")

HEAD_BYTES = 4096


@dataclass(frozen=True)
class FormatSpec:
    """One file format.

    Attributes
    ----------
    name : str
        Registry name.
    suffixes : tuple of str
        Usual file suffixes (lower case, with the dot).
    detect : callable
        ``detect(head: bytes) -> bool`` on the first :data:`HEAD_BYTES` bytes.
    loader : str
        ``"module:function"`` reading the file; imported on first use.
    description : str
        One line for ``--help`` and error messages.
    kind : {"curves", "stack"}
        What the file holds.
    suffix_claims : bool
        Whether a file with one of ``suffixes`` is taken for this format even when its content
        does not match (a damaged file, reported as such), or only when it does (``.txt``).
    """

    name: str
    suffixes: tuple[str, ...]
    detect: Callable[[bytes], bool]
    loader: str
    description: str
    kind: str = "curves"
    suffix_claims: bool = True

    def reader(self) -> Callable:
        """The function that reads this format (imported on first use)."""
        module, func = self.loader.split(":")
        return getattr(importlib.import_module(module), func)

    def load(self, path: str | Path, **options):
        """Read ``path`` with this format's reader."""
        return self.reader()(path, **options)


def _is_zip(head: bytes) -> bool:
    return head[:4] in (b"PK\x03\x04", b"PK\x05\x06")


def _is_jpk_text(head: bytes) -> bool:
    text = head.decode("latin-1", "replace").lstrip("\ufeff")
    return text.startswith("# TEXT EXPORT") or (
        text.startswith("#") and ("# segmentIndex:" in text or "# columns:" in text)
        and "# units:" in text)


def _is_thermal(head: bytes) -> bool:
    text = head.decode("utf-8", "replace")
    return text.startswith("#") and "spring constant:" in text and "parameter.f" in text


def _is_tiff(head: bytes) -> bool:
    return head[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")


def _is_hdf5(head: bytes) -> bool:
    return head[:8] == b"\x89HDF\r\n\x1a\n"


def _is_lif(head: bytes) -> bool:
    return len(head) >= 4 and int.from_bytes(head[:4], "little") == 0x70


FORMATS: tuple[FormatSpec, ...] = (
    FormatSpec("jpk-binary", (".jpk-force", ".jpk-force-map", ".jpk-qi-data",
                              ".jpk-qi-series", ".jpk-nt-force"),
               _is_zip, "afmconfocal.io.jpk.binary:read_jpk_binary",
               "JPK binary force file (single curve, force map, QI data or QI series)"),
    FormatSpec("jpk-txt", (".txt", ".out"), _is_jpk_text,
               "afmconfocal.io.jpk.text_export:read_jpk_text",
               "JPK Data Processing text export", suffix_claims=False),
    FormatSpec("tiff", (".tif", ".tiff", ".ome.tif", ".ome.tiff"), _is_tiff,
               "afmconfocal.io.stack_tiff:read_tiff_stack",
               "TIFF confocal stack (ImageJ hyperstack, OME-TIFF, Fiji export, BigTIFF)",
               kind="stack"),
    FormatSpec("hdf5", (".h5", ".hdf5"), _is_hdf5, "afmconfocal.io.stack_hdf5:read_hdf5_stack",
               "HDF5 confocal stack", kind="stack"),
    FormatSpec("lif", (".lif",), _is_lif, "afmconfocal.io.stack_lif:read_lif_stack",
               "Leica LIF confocal file (needs the lif extra)", kind="stack"),
)


def formats(kind: str | None = None) -> tuple[FormatSpec, ...]:
    """The registered formats holding ``kind`` (all when None)."""
    if kind is not None and kind not in KINDS:
        raise ValueError(f"unknown kind {kind!r}; known: {', '.join(KINDS)}")
    return tuple(s for s in FORMATS if kind is None or s.kind == kind)

#: Files the registry recognises but that hold no force curves, with a pointer.
NOT_CURVES: tuple[tuple[Callable[[bytes], bool], str], ...] = (
    (_is_thermal, "a JPK thermal-noise calibration export (.tnd), not a force curve; read "
                  "it with afmconfocal.io.jpk.read_thermal_noise"),
)


def sniff(path: str | Path) -> bytes:
    """The first bytes of ``path`` (raises :class:`LoaderError` naming the file)."""
    try:
        with open(path, "rb") as fh:
            return fh.read(HEAD_BYTES)
    except FileNotFoundError:
        raise LoaderError("no such file", path=path) from None
    except IsADirectoryError:
        raise LoaderError("is a folder, not a file", path=path) from None
    except OSError as exc:
        raise LoaderError(f"cannot read ({exc.strerror})", path=path) from None


def _suffix_spec(path: Path, specs: tuple[FormatSpec, ...]) -> FormatSpec | None:
    """The format whose suffix ``path`` carries (the longest suffix wins), or None."""
    name = path.name.lower()
    best = max(((len(x), s) for s in specs for x in s.suffixes if name.endswith(x)),
               key=lambda t: t[0], default=None)
    return None if best is None else best[1]


def detect_format(path: str | Path, kind: str | None = "curves", *,
                  head: bytes | None = None) -> FormatSpec:
    """The format of ``path``, recognised by content.

    Parameters
    ----------
    path : str or Path
        The file.
    kind : {"curves", "stack"} or None, default "curves"
        Only formats holding this (None: any registered format).
    head : bytes, optional
        The file's first bytes when already read (:func:`sniff`).

    Raises
    ------
    UnknownFormatError
        No registered format matches; the message names the suffix's usual
        format when the content contradicts it.
    """
    specs = formats(kind)
    head = sniff(path) if head is None else head
    for spec in specs:
        if spec.detect(head):
            return spec
    for detect, what in NOT_CURVES:
        if detect(head):
            raise UnknownFormatError(f"this is {what}", path=path)
    if not head:
        raise UnknownFormatError("empty file", path=path)
    if kind == "stack":
        raise UnknownFormatError("not a confocal stack (TIFF, HDF5 or Leica LIF)", path=path)
    expected = _suffix_spec(Path(path), specs)
    if expected is not None:
        raise UnknownFormatError(
            f"the suffix {Path(path).suffix.lower()!r} says {expected.description}, but the "
            "content is not (wrong extension or damaged file)", path=path)
    known = ", ".join(sorted({x for s in specs for x in s.suffixes}))
    raise UnknownFormatError(f"unrecognised file format (known: {known})", path=path)


def _walk(root: Path, skipped: list[Path] | None = None) -> Iterator[Path]:
    """Files under ``root``, not descending into output folders of a run (a batch's or a
    pipeline's ``--out`` inside the data folder; appended to ``skipped``) nor following
    folder symlinks."""
    from afmconfocal.util.atomic import is_output_dir

    for folder, dirs, names in os.walk(root):
        out = [d for d in dirs if is_output_dir(Path(folder) / d)]
        if skipped is not None:
            skipped.extend(Path(folder) / d for d in out)
        dirs[:] = [d for d in dirs if d not in out]
        for n in names:
            p = Path(folder) / n
            if p.is_file():
                yield p


#: The name tag of a pre-contact reference stack: ``X.reference.tif`` is the surface imaged
#: before the probe touched, for the stack ``X.tif`` beside it (the depth's reference level).
REFERENCE_TAG = ".reference"


def reference_stack(path: str | Path) -> Path | None:
    """The pre-contact reference stack of the stack ``path`` (``X.reference.tif`` beside
    ``X.tif``), or None when there is none."""
    p = Path(path)
    ref = p.with_name(p.stem + REFERENCE_TAG + p.suffix)
    return ref if ref.is_file() else None


def _is_reference(path: Path) -> bool:
    """``X.reference.tif`` with its stack ``X.tif`` beside it."""
    stem = path.stem
    return (stem.endswith(REFERENCE_TAG) and
            path.with_name(stem[: -len(REFERENCE_TAG)] + path.suffix).is_file())


def find_instrument_files(root: str | Path, exclude: str | Path | None = None,
                          skipped: list[Path] | None = None) -> list[tuple[Path, str]]:
    """Every instrument file under ``root`` (recursive, sorted) with its kind.

    A file counts when its suffix is a registered one and either its content matches a
    registered format (the content decides the kind) or the suffix claims it (a damaged
    ``.jpk-force`` is kept, so that the caller can report it); a ``.txt`` counts only when it is
    a JPK text export. Other files (truth JSON, plots, tables) are not picked up. ``root`` may
    be a single file, which is always kept (as ``"curves"`` unless it is a stack, so that the
    loader says what is wrong with it). Files under ``exclude`` and output folders of runs
    (an ``--out`` inside the data folder, appended to ``skipped`` when given) are left out,
    and folder symlinks are not followed.

    Returns
    -------
    list of (Path, str)
        Each file and its kind, ``"curves"`` or ``"stack"``; a pre-contact reference stack
        (:func:`reference_stack`) is ``"reference"``: it belongs to its stack, not a file of
        its own.
    """
    root = Path(root)
    single = root.is_file()
    paths = [root] if single else sorted(_walk(root, skipped))
    skip = None if exclude is None else Path(exclude).resolve()
    found = []
    for p in paths:
        spec = _suffix_spec(p, FORMATS)
        if not single and (spec is None or (skip is not None and skip in p.resolve().parents)):
            continue
        try:
            head = sniff(p)
        except LoaderError:
            head = b""
        matched = next((s for s in FORMATS if s.detect(head)), None) if head else None
        if matched is not None:  # the content decides
            kind = matched.kind
            if kind == "stack" and not single and _is_reference(p):
                kind = "reference"
            found.append((p, kind))
        elif single or spec.suffix_claims:
            found.append((p, "curves" if spec is None else spec.kind))
    return found
