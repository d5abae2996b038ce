"""HDF5 x-z stacks in the documented ``afmconfocal.stack/1`` layout.

Layout (SI units)::

    /                      attrs: layout = "afmconfocal.stack/1", any other scalar
                                  attributes (kept as metadata, e.g. objective_na,
                                  refractive_index, axial_scale)
    /frames                dataset (t, z, x), any integer or float dtype
                           attrs: pixel_size_x_m (float, required)
                                  pixel_size_z_m (float, required; nominal z step)
                                  frame_interval_s (float, optional)
                                  air_side ("top" | "bottom" | "unknown", optional)
                                  flip_x, flip_z (bool, optional)
    /frame_times_s         dataset (t,), optional; wins over frame_interval_s

A 2-D ``/frames`` is one frame. :func:`write_hdf5_stack` writes this layout.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from afmconfocal.io import limits
from afmconfocal.io.errors import CorruptFileError
from afmconfocal.io.stack_records import Orientation, Stack
from afmconfocal.util.atomic import write_with

__all__ = ["read_hdf5_stack", "write_hdf5_stack", "LAYOUT"]

#: Value of the root ``layout`` attribute.
LAYOUT = "afmconfocal.stack/1"


def _scalar(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    if isinstance(v, np.generic):
        return v.item()
    return v


def read_hdf5_stack(path: str | Path, *, channel: int = 0) -> dict[str, Any]:
    """Read an ``afmconfocal.stack/1`` HDF5 file into the pieces of a Stack.

    Parameters
    ----------
    path : str or Path
        The HDF5 file.
    channel : int, default 0
        Unused (one channel per file); kept for a uniform reader signature.

    Returns
    -------
    dict
        Keyword arguments of :func:`afmconfocal.io.stack.finish_stack`.
    """
    import h5py

    with h5py.File(path, "r") as h5:
        if "frames" not in h5:
            raise CorruptFileError("HDF5 file has no /frames dataset (layout "
                                   f"{LAYOUT}, see afmconfocal.io.stack_hdf5)", path=path)
        ds = h5["frames"]
        if not isinstance(ds, h5py.Dataset):
            raise CorruptFileError("/frames is not a dataset", path=path)
        limits.check_array(tuple(ds.shape), ds.dtype.itemsize, path, "/frames",
                           compressed=ds.compression is not None or ds.chunks is not None)
        frames = np.asarray(ds[()])
        a = {k: _scalar(v) for k, v in ds.attrs.items()}
        meta = {k: _scalar(v) for k, v in h5.attrs.items() if np.ndim(v) == 0}
        times = np.asarray(h5["frame_times_s"][()], float) if "frame_times_s" in h5 else None
    meta["format"] = "hdf5"
    orient = Orientation(air_side=str(a.get("air_side", "unknown")),
                         flip_x=bool(a.get("flip_x", False)), flip_z=bool(a.get("flip_z", False)),
                         z_stored_as="Z")

    def num(key: str) -> float | None:
        v = a.get(key)
        return None if v is None else float(v)

    return {"frames": frames, "pixel_size_x_m": num("pixel_size_x_m"),
            "pixel_size_z_m": num("pixel_size_z_m"), "frame_interval_s": num("frame_interval_s"),
            "frame_times_s": times, "orientation": orient, "metadata": meta}


def write_hdf5_stack(path: str | Path, stack: Stack) -> Path:
    """Write ``stack`` in the ``afmconfocal.stack/1`` layout (atomically).

    Parameters
    ----------
    path : str or Path
        Output file.
    stack : Stack
        The stack; scalar metadata values are written as root attributes.

    Returns
    -------
    Path
    """
    import h5py

    def writer(tmp: Path) -> None:
        with h5py.File(tmp, "w") as h5:
            h5.attrs["layout"] = LAYOUT
            for k, v in stack.metadata.items():
                if isinstance(v, str | int | float | bool) and k != "layout":
                    h5.attrs[k] = v
            ds = h5.create_dataset("frames", data=stack.frames)
            ds.attrs["pixel_size_x_m"] = stack.pixel_size_x_m
            ds.attrs["pixel_size_z_m"] = stack.pixel_size_z_m
            ds.attrs["air_side"] = stack.orientation.air_side
            ds.attrs["flip_x"] = stack.orientation.flip_x
            ds.attrs["flip_z"] = stack.orientation.flip_z
            if np.all(np.isfinite(stack.frame_times_s)):
                h5.create_dataset("frame_times_s", data=stack.frame_times_s)

    return write_with(path, writer)
