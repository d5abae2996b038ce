"""Check images: each frame with the fitted sphere, the surface and the fold drawn on it.

Frames are shown with isotropic actual distances (rows stretched by the axial
scale), contrast-stretched to 8 bits; sphere in green, column surface in yellow,
the marching-squares contour (precise mode) in orange, the far field in blue,
the fold line (mouth to tip) in red, flags written at the top. PNG files are
encoded with OpenCV; the animation is a GIF written with Pillow (imported only
here). Every file is written atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from io import BytesIO
from pathlib import Path

import numpy as np

from afmconfocal.confocal.frames import FrameResult
from afmconfocal.util.atomic import write_bytes

__all__ = ["render_overlay", "write_overlays"]


def render_overlay(frame: np.ndarray, result: FrameResult, *, dx_m: float, dz_act_m: float,
                   scale: float = 2.0) -> np.ndarray:
    """Draw one frame's results; returns an RGB uint8 image.

    Parameters
    ----------
    frame : ndarray, shape (z, x)
        Raw frame (as stored; flipped here when the analysis flipped it).
    result : FrameResult
    dx_m, dz_act_m : float
        Column spacing and actual row spacing, m.
    scale : float, default 2
        Output pixels per input column.
    """
    import cv2

    img = np.asarray(frame, np.float32)
    if result.flipped:
        img = img[::-1]
    lo, hi = np.nanpercentile(img, (0.5, 99.5)) if np.isfinite(img).any() else (0.0, 1.0)
    img = np.nan_to_num(img, nan=lo, posinf=hi, neginf=lo)
    g = np.clip((img - lo) / max(hi - lo, 1e-9) * 255, 0, 255).astype(np.uint8)
    nz, nx = g.shape
    sx = scale
    sz = scale * dz_act_m / dx_m
    big = cv2.resize(g, (int(round(nx * sx)), int(round(nz * sz))), interpolation=cv2.INTER_LINEAR)
    rgb = cv2.cvtColor(big, cv2.COLOR_GRAY2RGB)

    def px(x_m: float, z_m: float) -> tuple[int, int]:
        return int(round((x_m / dx_m + 0.5) * sx - 0.5)), int(round((z_m / dz_act_m + 0.5) * sz
                                                                    - 0.5))

    if result.surface_x_m.size:
        ok = np.isfinite(result.surface_z_m)
        pts = np.array([px(x, z) for x, z in zip(result.surface_x_m[ok], result.surface_z_m[ok],
                                                 strict=True)], np.int32)
        if len(pts) > 1:
            cv2.polylines(rgb, [pts.reshape(-1, 1, 2)], False, (255, 220, 0), 1, cv2.LINE_AA)
    if result.contour_x_m.size > 1:          # marching squares (precise): may fold back
        pts = np.array([px(x, z) for x, z in zip(result.contour_x_m, result.contour_z_m,
                                                 strict=True)], np.int32)
        cv2.polylines(rgb, [pts.reshape(-1, 1, 2)], False, (255, 140, 0), 1, cv2.LINE_AA)
    if np.isfinite(result.far_field_z_m):
        y = px(0, result.far_field_z_m)[1]
        cv2.line(rgb, (0, y), (rgb.shape[1] - 1, y), (60, 120, 255), 1, cv2.LINE_AA)
    if np.isfinite(result.center_x_m):
        c = px(result.center_x_m, result.center_z_m)
        t = np.linspace(0, 2 * np.pi, 200)
        circ = np.array([px(result.center_x_m + result.radius_m * np.cos(a),
                            result.center_z_m + result.radius_m * np.sin(a)) for a in t], np.int32)
        cv2.polylines(rgb, [circ.reshape(-1, 1, 2)], True, (0, 230, 0), 1, cv2.LINE_AA)
        cv2.drawMarker(rgb, c, (0, 230, 0), cv2.MARKER_CROSS, 8, 1)
    if result.fold.detected:
        f = result.fold
        cv2.line(rgb, px(f.mouth_x_m, f.mouth_z_m), px(f.tip_x_m, f.tip_z_m), (255, 40, 40), 2,
                 cv2.LINE_AA)
    text = f"frame {result.frame}"
    if np.isfinite(result.depth_m):
        text += f"  d={result.depth_m * 1e6:.2f} um"
    if result.fold.detected:
        text += f"  fold={result.fold.length_m * 1e6:.2f} um"
    if result.flags:
        text += "  [" + ",".join(result.flags) + "]"
    cv2.putText(rgb, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return rgb


def write_overlays(out_dir: str | Path, frames: np.ndarray, results: Sequence[FrameResult], *,
                   dx_m: float, dz_act_m: float, max_png: int = 50, gif: bool = True,
                   frame_interval_s: float | None = None) -> list[Path]:
    """Write ``overlay_NNNN.png`` (at most ``max_png``, evenly spaced) and ``overlay.gif``.

    Returns
    -------
    list of Path
        The files written.
    """
    import cv2

    out = Path(out_dir)
    written: list[Path] = []
    n = len(results)
    if n == 0:
        return written
    pick = set(np.unique(np.linspace(0, n - 1, min(n, max_png)).round().astype(int)).tolist())
    images = []
    for i, r in enumerate(results):
        rgb = render_overlay(frames[r.frame], r, dx_m=dx_m, dz_act_m=dz_act_m)
        if i in pick:
            ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
            if ok:
                written.append(write_bytes(out / f"overlay_{r.frame:04d}.png", buf.tobytes()))
        if gif:
            images.append(rgb)
    if gif and images:
        try:
            from PIL import Image
        except ImportError:  # pragma: no cover - Pillow comes with matplotlib
            return written
        step = max(1, len(images) // 200)
        pil = [Image.fromarray(im) for im in images[::step]]
        ms = int(1000 * (frame_interval_s or 0.2) * step)
        bio = BytesIO()
        pil[0].save(bio, format="GIF", save_all=True, append_images=pil[1:],
                    duration=max(ms, 40), loop=0)
        written.append(write_bytes(out / "overlay.gif", bio.getvalue()))
    return written
