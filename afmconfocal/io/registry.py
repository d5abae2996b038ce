"""The registry of force-curve file formats, recognised by content.

Each :class:`FormatSpec` names a format, the suffixes it usually carries, a
``detect(head, path)`` predicate over the first bytes of the file and the
``load(path, **options)`` function that reads it. :func:`detect_format` tries
them in order; the suffix only decides the order and the error message.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from afmconfocal.io.errors import LoaderError, UnknownFormatError

__all__ = ["FormatSpec", "FORMATS", "detect_format", "sniff"]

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
    """

    name: str
    suffixes: tuple[str, ...]
    detect: Callable[[bytes], bool]
    loader: str
    description: str

    def load(self, path: str | Path, **options):
        module, func = self.loader.split(":")
        return getattr(importlib.import_module(module), func)(path, **options)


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


FORMATS: tuple[FormatSpec, ...] = (
    FormatSpec("jpk-binary", (".jpk-force", ".jpk-force-map", ".jpk-qi-data",
                              ".jpk-qi-series", ".jpk-nt-force"),
               _is_zip, "afmconfocal.io.jpk.binary:read_jpk_binary",
               "JPK binary force file (single curve, force map, QI data or QI series)"),
    FormatSpec("jpk-txt", (".txt", ".out"), _is_jpk_text,
               "afmconfocal.io.jpk.text_export:read_jpk_text",
               "JPK Data Processing text export"),
)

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


def detect_format(path: str | Path) -> FormatSpec:
    """The format of ``path``, recognised by content.

    Raises
    ------
    UnknownFormatError
        No registered format matches; the message names the suffix's usual
        format when the content contradicts it.
    """
    head = sniff(path)
    suffix = Path(path).suffix.lower()
    for spec in FORMATS:
        if spec.detect(head):
            return spec
    for detect, what in NOT_CURVES:
        if detect(head):
            raise UnknownFormatError(f"this is {what}", path=path)
    if not head:
        raise UnknownFormatError("empty file", path=path)
    expected = [s for s in FORMATS if suffix in s.suffixes]
    if expected:
        raise UnknownFormatError(
            f"the suffix {suffix!r} says {expected[0].description}, but the content is not "
            "(wrong extension or damaged file)", path=path)
    known = ", ".join(sorted({x for s in FORMATS for x in s.suffixes}))
    raise UnknownFormatError(f"unrecognised file format (known: {known})", path=path)
