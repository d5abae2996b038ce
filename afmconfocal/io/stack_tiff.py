"""TIFF x-z stacks: ImageJ / Fiji hyperstacks, OME-TIFF and plain TIFF with resolution tags.

Where the physical sizes come from:

* **ImageJ / Fiji**: x pixel size ``1/XResolution``, row (z) pixel size
  ``1/YResolution``, unit from the ``unit`` key of the ImageJ description,
  frame interval ``finterval`` (s). ImageJ's ``spacing`` is the *slice* spacing of
  a z-stack, not the z pixel of an x-z frame; it is kept in the metadata only.
  Fiji opens a Leica x-z(-t) scan as an XY(-T) series whose Y is z (Bio-Formats
  "XZ scan - swap Y and Z"), so a TIFF saved from Fiji carries the z step in
  ``YResolution``: that is what is read here.
* **OME-TIFF**: ``Pixels@PhysicalSizeX`` and, for the rows, ``PhysicalSizeY`` (z
  stored as Y, as Bio-Formats does) or ``PhysicalSizeZ`` when the image is a
  native x-z plane (``SizeY == 1``); units from ``*Unit`` (default µm); frame
  interval from ``TimeIncrement`` or the planes' ``DeltaT``.
* **Plain TIFF**: resolution tags with ``ResolutionUnit`` inch or cm; none means
  unknown (supply the sizes).

A frame axis ``T`` is used when present; otherwise a remaining ``Z`` / ``I`` /
``Q`` axis is taken as the frame axis (recorded in ``metadata["frame_axis"]``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from afmconfocal.io import limits
from afmconfocal.io.errors import CorruptFileError
from afmconfocal.io.stack_records import Orientation

__all__ = ["read_tiff_stack", "UNIT_TO_M"]

#: Length units seen in ImageJ descriptions and OME attributes, in metres.
UNIT_TO_M: dict[str, float] = {
    "m": 1.0, "meter": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "μm": 1e-6,
    "\\u00b5m": 1e-6, "micron": 1e-6, "microns": 1e-6, "micrometer": 1e-6, "nm": 1e-9,
    "inch": 0.0254, "in": 0.0254,
}
_TIME_TO_S = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "min": 60.0, "h": 3600.0}


def _unit(name: Any) -> float | None:
    if name is None:
        return None
    return UNIT_TO_M.get(str(name).strip().lower())


def _resolution(page: Any, tag: str) -> float | None:
    """Pixels per unit from a rational resolution tag (None when absent or zero)."""
    t = page.tags.get(tag)
    if t is None:
        return None
    num, den = t.value if isinstance(t.value, tuple) else (t.value, 1)
    if not num or not den:
        return None
    return float(num) / float(den)


def _arrange(arr: np.ndarray, axes: str, channel: int, path: Any) -> tuple[np.ndarray, str, str]:
    """Return ``(frames (t, rows, x), row_axis, frame_axis)`` from a tifffile series."""
    axes = axes.upper()
    if "S" in axes and arr.shape[axes.index("S")] == 1:
        arr = np.take(arr, 0, axis=axes.index("S"))
        axes = axes.replace("S", "")
    if "C" in axes:
        n_c = arr.shape[axes.index("C")]
        if not 0 <= channel < n_c:
            raise CorruptFileError(f"channel {channel} not in file ({n_c} channels)", path=path)
        arr = np.take(arr, channel, axis=axes.index("C"))
        axes = axes.replace("C", "")
    if "X" not in axes:
        raise CorruptFileError(f"no X axis in TIFF series (axes {axes!r})", path=path)
    row_axis = "Y" if "Y" in axes else ("Z" if "Z" in axes else None)
    if row_axis is None:
        raise CorruptFileError(f"no Y or Z axis in TIFF series (axes {axes!r})", path=path)
    rest = [a for a in axes if a not in (row_axis, "X")]
    frame_axis = "T" if "T" in rest else (rest[0] if rest else "")
    for a in [a for a in rest if a != frame_axis]:  # other axes: first index
        arr = np.take(arr, 0, axis=axes.index(a))
        axes = axes.replace(a, "")
    order = ([axes.index(frame_axis)] if frame_axis else []) + [axes.index(row_axis),
                                                                 axes.index("X")]
    arr = np.transpose(arr, order)
    if not frame_axis:
        arr = arr[None]
    return arr, row_axis, frame_axis


def _ome(tf: Any, path: Any) -> dict[str, Any]:
    import tifffile

    xml = tifffile.xml2dict(tf.ome_metadata)
    ome = xml.get("OME", xml)
    image = ome.get("Image")
    image = image[0] if isinstance(image, list) else image
    px = image["Pixels"]
    size_y = int(px.get("SizeY", 0))
    out: dict[str, Any] = {"format": "ome-tiff", "ome_pixels": {k: v for k, v in px.items()
                                                                if not isinstance(v, dict | list)}}

    def size(key: str) -> float | None:
        v = px.get(key)
        if v is None:
            return None
        scale = _unit(px.get(f"{key}Unit", "µm"))
        return None if scale is None else float(v) * scale

    out["dx"] = size("PhysicalSizeX")
    out["dz_from_y"] = size("PhysicalSizeY")
    out["dz_from_z"] = size("PhysicalSizeZ")
    out["size_y"] = size_y
    dt = px.get("TimeIncrement")
    if dt is not None:
        dt = float(dt) * _TIME_TO_S.get(str(px.get("TimeIncrementUnit", "s")), 1.0)
    else:
        planes = px.get("Plane") or []
        planes = planes if isinstance(planes, list) else [planes]
        ts = sorted({float(p["DeltaT"]) for p in planes if isinstance(p, dict) and "DeltaT" in p})
        if len(ts) > 1:
            dt = float(np.median(np.diff(ts)))
    out["dt"] = dt
    return out


def read_tiff_stack(path: str | Path, *, channel: int = 0) -> dict[str, Any]:
    """Read a TIFF x-z(-t) stack into the pieces of a :class:`~afmconfocal.io.Stack`.

    Parameters
    ----------
    path : str or Path
        ImageJ hyperstack, OME-TIFF or plain TIFF.
    channel : int, default 0
        Channel index when the file holds several.

    Returns
    -------
    dict
        Keyword arguments of :func:`afmconfocal.io.stack.finish_stack`.
    """
    import tifffile

    with tifffile.TiffFile(path) as tf:
        if not tf.series:
            raise CorruptFileError("TIFF holds no image series", path=path)
        series = tf.series[0]
        page0 = tf.pages[0]
        limits.check_array(tuple(series.shape), np.dtype(series.dtype).itemsize, path,
                           "TIFF series", compressed=int(getattr(page0, "compression", 1)) != 1)
        arr = series.asarray()
        page = tf.pages[0]
        meta: dict[str, Any] = {"format": "tiff", "axes": series.axes}
        xres, yres = _resolution(page, "XResolution"), _resolution(page, "YResolution")
        runit = page.tags.get("ResolutionUnit")
        runit = int(runit.value) if runit is not None else 1
        frames, row_axis, frame_axis = _arrange(arr, series.axes, channel, path)
        meta["frame_axis"] = frame_axis or None
        dx = dz = dt = None
        if tf.is_ome and tf.ome_metadata:
            ome = _ome(tf, path)
            meta.update({k: v for k, v in ome.items() if k not in ("dx", "dz_from_y",
                                                                   "dz_from_z", "dt")})
            dx = ome["dx"]
            dz = ome["dz_from_y"] if row_axis == "Y" else ome["dz_from_z"]
            dt = ome["dt"]
        elif tf.is_imagej:
            ij = dict(tf.imagej_metadata or {})
            meta["format"] = "imagej-tiff"
            meta["imagej"] = {k: v for k, v in ij.items() if isinstance(v, str | int | float)}
            scale = _unit(ij.get("unit")) or {2: 0.0254, 3: 0.01}.get(runit)
            if scale is not None:
                dx = scale / xres if xres else None
                dz = scale / yres if yres else None
            if ij.get("finterval"):
                dt = float(ij["finterval"])
            if "spacing" in ij:
                meta["imagej_spacing_note"] = ("ImageJ 'spacing' is the slice spacing, not the "
                                               "z pixel of an x-z frame; YResolution used")
        else:
            scale = {2: 0.0254, 3: 0.01}.get(runit)
            if scale is not None:
                dx = scale / xres if xres else None
                dz = scale / yres if yres else None
    orientation = Orientation(z_stored_as=row_axis)
    return {"frames": frames, "pixel_size_x_m": dx, "pixel_size_z_m": dz,
            "frame_interval_s": dt, "orientation": orientation, "metadata": meta}
