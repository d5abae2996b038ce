"""Confocal x-z stacks: one record type for every format, and ``load_stack``.

A :class:`Stack` holds the frames of an x-z (or x-z-t) scan as a ``(t, z, x)``
array, the physical pixel sizes in m (``pixel_size_z_m`` is the *nominal* z
step, before any axial scaling), the frame times in s, the orientation flags the
file declares and the source metadata. The format is recognised by content:

=========  ==================================================  ==========================
format     recognised by                                        module
=========  ==================================================  ==========================
TIFF       ``II*\\0`` / ``MM\\0*`` (ImageJ hyperstack, OME-TIFF,  :mod:`.stack_tiff`
           Fiji exports of LIF x-z scans, BigTIFF)
HDF5       ``\\x89HDF\\r\\n\\x1a\\n`` (layout in :mod:`.stack_hdf5`)   :mod:`.stack_hdf5`
LIF        Leica LAS X ``0x70`` test value + XML header         :mod:`.stack_lif` (``lif``
                                                                extra, ``readlif``)
=========  ==================================================  ==========================
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from afmconfocal.io.errors import CorruptFileError, LoaderError
from afmconfocal.io.registry import FORMATS, detect_format, sniff
from afmconfocal.io.stack_records import Orientation, Stack, finish_stack

__all__ = ["Stack", "Orientation", "load_stack", "detect_stack_format", "finish_stack"]


def detect_stack_format(path: str | Path) -> str:
    """Return ``"tiff"``, ``"hdf5"`` or ``"lif"`` from the file's first bytes (the registry).

    Raises
    ------
    LoaderError
        :class:`CorruptFileError` when unreadable, :class:`UnknownFormatError`
        when the content is none of these.
    """
    try:
        head = sniff(path)
    except LoaderError as exc:
        raise CorruptFileError(f"cannot read file ({exc.reason})", path=path) from None
    return detect_format(path, "stack", head=head).name


def load_stack(
    path: str | Path,
    *,
    pixel_size_x_m: float | None = None,
    pixel_size_z_m: float | None = None,
    frame_interval_s: float | None = None,
    image: int | str | None = None,
    channel: int = 0,
) -> Stack:
    """Load a confocal x-z(-t) stack, recognised by content.

    Parameters
    ----------
    path : str or Path
        ImageJ / Fiji TIFF, OME-TIFF, HDF5 (layout in :mod:`afmconfocal.io.stack_hdf5`)
        or Leica ``.lif`` (needs the ``lif`` extra).
    pixel_size_x_m, pixel_size_z_m : float, optional
        Override (or supply) the lateral pixel size and the nominal z step, m.
    frame_interval_s : float, optional
        Override (or supply) the frame interval, s.
    image : int or str, optional
        LIF only: the image (index or name); default the first x-z image.
    channel : int, default 0
        The channel to read when the file holds several.

    Returns
    -------
    Stack

    Raises
    ------
    LoaderError
        :class:`UnknownFormatError`, :class:`CorruptFileError`,
        :class:`EmptyStackError` or :class:`MissingPixelSizeError`, naming the file.
    """
    fmt = detect_stack_format(path)
    reader = next(s for s in FORMATS if s.name == fmt).reader()
    kwargs: dict[str, Any] = {"channel": channel}
    if fmt == "lif":
        kwargs["image"] = image
    try:
        parts = reader(path, **kwargs)
    except LoaderError:
        raise
    except (OSError, ValueError, KeyError, IndexError, TypeError) as exc:
        raise CorruptFileError(f"cannot read {fmt} stack ({type(exc).__name__}: {exc})",
                               path=path) from None
    if pixel_size_x_m is not None:
        parts["pixel_size_x_m"] = pixel_size_x_m
    if pixel_size_z_m is not None:
        parts["pixel_size_z_m"] = pixel_size_z_m
    if frame_interval_s is not None:
        parts["frame_interval_s"] = frame_interval_s
        parts["frame_times_s"] = None
    return finish_stack(path=path, **parts)
