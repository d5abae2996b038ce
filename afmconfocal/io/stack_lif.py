"""Leica LAS X ``.lif`` x-z and x-z-t scans through ``readlif`` (the ``lif`` extra).

LIF dimensions carry a ``DimID`` (1 = x, 2 = y, 3 = z, 4 = t). An x-z(-t) scan has
dims X, Z (, T) and no Y, so its display dimensions are ``(1, 3)``; readlif's
``get_frame`` refuses it and each frame is read with
``get_plane(c=channel, requested_dims={4: t})`` (a PIL image of size (x, z), i.e.
an array of shape (z, x)). Pixel sizes are ``1 / scale_n[k]`` µm (readlif uses
``(N - 1) / Length``, the Leica convention; Bio-Formats' "old physical size"
option uses ``Length / N``, 1/N smaller), the frame interval ``1 / scale_n[4]`` s.

Orientation flags (``FlipX``, ``FlipY``, ``IsInverseMicroscopeModel``, from the
``ATLConfocalSettingDefinition`` attributes) are recorded in
:class:`~afmconfocal.io.stack.Orientation`, not applied: readlif documents that
it does not apply them, and the analysis checks the air side against the image.
Objective, NA, immersion refractive index, scan mode and times are kept in the
metadata.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from afmconfocal.io.errors import CorruptFileError, EmptyStackError, LoaderError
from afmconfocal.io.stack_records import Orientation

__all__ = ["read_lif_stack", "LIF_SETTING_KEYS"]

#: Settings copied from ``ATLConfocalSettingDefinition`` into the metadata.
LIF_SETTING_KEYS = ("ScanMode", "FlipX", "FlipY", "SwapXY", "IsInverseMicroscopeModel",
                    "ZUseModeName", "ObjectiveName", "NumericalAperture", "RefractionIndex",
                    "Pinhole", "PinholeAiry", "Zoom", "CycleTime", "LineTime", "FrameTime")


def _import_readlif() -> Any:
    try:
        from readlif.reader import LifFile
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("reading Leica .lif files needs the optional 'lif' extra: "
                          "pip install 'afmconfocal[lif]' (installs readlif)") from None
    return LifFile


def _flag(settings: dict[str, Any], key: str) -> bool | None:
    v = settings.get(key)
    if v is None:
        return None
    try:
        return bool(int(float(v)))
    except ValueError:
        return None


def _pick_image(lif: Any, image: int | str | None, path: Any) -> Any:
    images = list(lif.image_list)
    if not images:
        raise EmptyStackError("the LIF file holds no images", path=path)
    if isinstance(image, int):
        return lif.get_image(image)
    if isinstance(image, str):
        return lif.get_image_by_name(image)
    for i, info in enumerate(images):
        dims = info.get("dims_n", {})
        if 3 in dims and 2 not in dims:
            return lif.get_image(i)
    raise CorruptFileError("no x-z image in the LIF file (dims with z and without y); "
                           "choose one with image=", path=path)


def read_lif_stack(path: str | Path, *, image: int | str | None = None,
                   channel: int = 0) -> dict[str, Any]:
    """Read a Leica x-z(-t) image into the pieces of a Stack.

    Parameters
    ----------
    path : str or Path
        The ``.lif`` file.
    image : int or str, optional
        Image index or name; default the first x-z image.
    channel : int, default 0
        Channel index.

    Returns
    -------
    dict
        Keyword arguments of :func:`afmconfocal.io.stack.finish_stack`.
    """
    LifFile = _import_readlif()
    try:
        lif = LifFile(str(path))
    except LoaderError:
        raise
    except Exception as exc:  # readlif raises ValueError / struct.error on bad files
        raise CorruptFileError(f"not a readable LIF file ({type(exc).__name__}: {exc})",
                               path=path) from None
    img = _pick_image(lif, image, path)
    dims = dict(img.dims_n)
    if 3 not in dims or 1 not in dims:
        raise CorruptFileError(f"image {img.name!r} is not an x-z scan (dims {dims})", path=path)
    if not 0 <= channel < int(img.channels):
        raise CorruptFileError(f"channel {channel} not in image ({img.channels})", path=path)
    n_t = int(dims.get(4, 1))
    planes = [np.asarray(img.get_plane(c=channel, requested_dims={4: t} if 4 in dims else {}))
              for t in range(n_t)]
    frames = np.stack(planes) if planes else np.zeros((0, 0, 0))
    scale = dict(img.scale_n)
    dx = 1e-6 / scale[1] if scale.get(1) else None
    dz = 1e-6 / scale[3] if scale.get(3) else None
    dt = 1.0 / scale[4] if scale.get(4) else None
    settings = dict(img.settings or {})
    meta: dict[str, Any] = {"format": "lif", "image_name": img.name, "dims_n": dims,
                            "bit_depth": tuple(img.bit_depth),
                            "pixel_size_convention": "(N-1)/Length (readlif, Leica)"}
    meta.update({k: settings[k] for k in LIF_SETTING_KEYS if k in settings})
    orient = Orientation(air_side="unknown", flip_x=bool(_flag(settings, "FlipX")),
                         flip_z=bool(_flag(settings, "FlipY")),
                         inverted_stand=_flag(settings, "IsInverseMicroscopeModel"),
                         z_stored_as="Z")
    return {"frames": frames, "pixel_size_x_m": dx, "pixel_size_z_m": dz,
            "frame_interval_s": dt, "orientation": orient, "metadata": meta}
