"""The confocal stack record: :class:`Stack`, its :class:`Orientation`, and :func:`finish_stack`.

Every stack reader (:mod:`.stack_tiff`, :mod:`.stack_hdf5`, :mod:`.stack_lif`) returns the pieces
that :func:`finish_stack` validates into a :class:`Stack`; :func:`afmconfocal.io.load_stack`
chooses the reader from the format registry.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from afmconfocal.io.errors import CorruptFileError, EmptyStackError, MissingPixelSizeError

__all__ = ["Stack", "Orientation", "finish_stack"]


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
