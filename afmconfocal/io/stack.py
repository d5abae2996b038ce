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

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from afmconfocal.io.errors import (
    CorruptFileError,
    EmptyStackError,
    LoaderError,
    MissingPixelSizeError,
    UnknownFormatError,
)

__all__ = ["Stack", "Orientation", "load_stack", "detect_stack_format", "finish_stack"]


@dataclass(frozen=True)
class Orientation:
    """Orientation of the frames as stored and as declared by the file.

    Attributes
    ----------
    air_side : {"top", "bottom", "unknown"}
        Where the air / probe side is in the stored rows (row 0 = top). The
        analysis checks it against the image (bright dyed PDMS below dark air).
    flip_x, flip_z : bool
        Flip flags the file declares (e.g. LIF ``FlipX`` / ``FlipY``); recorded,
        not applied.
    inverted_stand : bool or None
        Inverted microscope (LIF ``IsInverseMicroscopeModel``), when known.
    z_stored_as : str
        The file axis that holds z (``"Y"`` for Fiji exports of x-z scans,
        ``"Z"`` for native x-z data).
    """

    air_side: str = "unknown"
    flip_x: bool = False
    flip_z: bool = False
    inverted_stand: bool | None = None
    z_stored_as: str = "Y"


@dataclass(frozen=True)
class Stack:
    """A confocal x-z(-t) stack in SI units.

    Attributes
    ----------
    frames : ndarray, shape (t, z, x)
        Pixel values (any real dtype), rows along z, columns along x.
    pixel_size_x_m : float
        Lateral pixel size, m.
    pixel_size_z_m : float
        Nominal z step (stage / galvo displacement per row), m. Multiply by the
        axial scale factor for actual distances inside the sample.
    frame_times_s : ndarray, shape (t,)
        Frame start times, s (``NaN`` when the file states no frame interval).
    orientation : Orientation
        Declared orientation flags.
    metadata : dict
        Source metadata (format, keys read, objective NA, refractive index…).
    path : str or None
        The file read.
    """

    frames: np.ndarray
    pixel_size_x_m: float
    pixel_size_z_m: float
    frame_times_s: np.ndarray
    orientation: Orientation = field(default_factory=Orientation)
    metadata: dict[str, Any] = field(default_factory=dict)
    path: str | None = None

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.frames.shape[0])

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(t, z, x)``."""
        return tuple(int(s) for s in self.frames.shape)  # type: ignore[return-value]

    def replace(self, **changes: Any) -> Stack:
        """Return a copy with some fields replaced."""
        return dataclasses.replace(self, **changes)


def detect_stack_format(path: str | Path) -> str:
    """Return ``"tiff"``, ``"hdf5"`` or ``"lif"`` from the file's first bytes.

    Raises
    ------
    LoaderError
        :class:`CorruptFileError` when unreadable, :class:`UnknownFormatError`
        when the content is none of these.
    """
    try:
        with open(path, "rb") as fh:
            head = fh.read(16)
    except OSError as exc:
        raise CorruptFileError(f"cannot read file ({exc.strerror or exc})", path=path) from None
    if head[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        return "tiff"
    if head[:8] == b"\x89HDF\r\n\x1a\n":
        return "hdf5"
    if len(head) >= 4 and int.from_bytes(head[:4], "little") == 0x70:
        return "lif"
    raise UnknownFormatError("not a confocal stack (TIFF, HDF5 or Leica LIF)", path=path)


def finish_stack(
    frames: np.ndarray,
    *,
    path: str | Path | None,
    pixel_size_x_m: float | None,
    pixel_size_z_m: float | None,
    frame_interval_s: float | None = None,
    frame_times_s: np.ndarray | None = None,
    orientation: Orientation | None = None,
    metadata: dict[str, Any] | None = None,
) -> Stack:
    """Validate the pieces a format module read and build the :class:`Stack`.

    Raises
    ------
    EmptyStackError
        No frames, or frames without pixels.
    MissingPixelSizeError
        A pixel size is missing or not a positive finite number.
    """
    frames = np.asarray(frames)
    if frames.ndim == 2:
        frames = frames[None]
    if frames.ndim != 3:
        raise CorruptFileError(f"expected (t, z, x) frames, got shape {frames.shape}", path=path)
    if frames.shape[0] == 0 or frames.shape[1] == 0 or frames.shape[2] == 0:
        raise EmptyStackError(f"the stack holds no pixels (shape {frames.shape})", path=path)
    missing = tuple(name for name, v in (("pixel_size_x_m", pixel_size_x_m),
                                          ("pixel_size_z_m", pixel_size_z_m))
                    if v is None or not np.isfinite(v) or v <= 0)
    if missing:
        raise MissingPixelSizeError(
            f"no physical pixel size for {', '.join(missing)}; supply it with "
            f"load_stack(path, {missing[0]}=...) or --pixel-size-x / --pixel-size-z (m)",
            path=path, missing=missing)
    n = frames.shape[0]
    if frame_times_s is not None:
        times = np.asarray(frame_times_s, dtype=float).reshape(-1)
        if times.size != n:
            raise CorruptFileError(f"{times.size} frame times for {n} frames", path=path)
    elif frame_interval_s is not None and np.isfinite(frame_interval_s) and frame_interval_s > 0:
        times = np.arange(n) * float(frame_interval_s)
    else:
        times = np.full(n, np.nan)
    return Stack(frames=frames, pixel_size_x_m=float(pixel_size_x_m),
                 pixel_size_z_m=float(pixel_size_z_m), frame_times_s=times,
                 orientation=orientation or Orientation(), metadata=dict(metadata or {}),
                 path=None if path is None else str(path))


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
    if fmt == "tiff":
        from afmconfocal.io.stack_tiff import read_tiff_stack as reader
    elif fmt == "hdf5":
        from afmconfocal.io.stack_hdf5 import read_hdf5_stack as reader
    else:
        from afmconfocal.io.stack_lif import read_lif_stack as reader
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
