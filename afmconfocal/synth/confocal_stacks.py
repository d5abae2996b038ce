"""Synthetic confocal x-z-t stacks of a sphere dragged on dyed PDMS, with ground truth.

``generate(out_dir, seed)`` writes two small ImageJ TIFF stacks into ``out_dir``
(256 × 128 pixels, 0.2 µm lateral pixels, 0.2 µm nominal z step, axial scale
1.642, R = 8.5 µm, d/R = 0.4, SNR 8, 16 frames, 0.5 s apart) with a
``.truth.json`` beside each:

* ``confocal_folding.tif``: at rest (frames 0-2), dragged (the trailing contact
  widens), a self-contacting fold forms at the leading edge (frames 6-8, growing
  to 3 µm), travels under the sphere (9-12) and releases (13: gone);
* ``confocal_nonfolding.tif``: the same drag without a fold.

The truth JSON (schema ``afmconfocal.confocal-truth/1``) holds the scene (pixel
sizes, axial scale, PSF, SNR) and per frame the sphere centre (x, z actual,
z downward from row 0), depth, far-field surface, contact edges, fold (mouth,
tip, length; null when none) and the analytic surface per column.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from afmconfocal.synth.confocal_render import FrameState, Scene, render_frame
from afmconfocal.util.atomic import write_text, write_with

__all__ = ["generate", "make_stack", "write_imagej_stack", "drag_states", "random_states",
           "SAMPLE_SCENE",
           "FRAME_INTERVAL_S", "TRUTH_SCHEMA"]

TRUTH_SCHEMA = "afmconfocal.confocal-truth/1"
#: Frame interval of the sample stacks, s.
FRAME_INTERVAL_S = 0.5
#: Scene of the sample stacks.
SAMPLE_SCENE = Scene()


def drag_states(n_frames: int = 16, *, fold: bool = True, center_x_m: float = 25.6e-6,
                depth_m: float = 3.4e-6, fold_length_m: float = 3.0e-6) -> list[FrameState]:
    """Frame states of a rest-drag sequence, with or without a fold (16-frame timeline)."""
    states = []
    a = np.sqrt(8.5e-6 * depth_m)
    for i in range(n_frames):
        k = i * 16 / n_frames
        drag = max(0.0, k - 2)
        st = FrameState(center_x_m=center_x_m + 0.04e-6 * drag, depth_m=depth_m,
                        a_trail_factor=1.0 + min(0.12, 0.03 * drag))
        if fold and 6 <= k < 13:
            if k < 9:                       # forming at the leading edge
                length = fold_length_m * min(1.0, (k - 5) / 3)
                mouth = st.center_x_m + a + 0.4e-6
            else:                           # travelling under the sphere
                length = fold_length_m
                mouth = st.center_x_m + a * (1 - 0.45 * (k - 8))
            st = replace(st, fold_length_m=length, fold_mouth_x_m=mouth)
        states.append(st)
    return states


def random_states(n_frames: int, seed: int, *, fold_fraction: float = 0.5,
                  depth_range_m: tuple[float, float] = (1.0e-6, 3.5e-6),
                  fold_length_range_m: tuple[float, float] = (0.5e-6, 4.0e-6),
                  center_range_m: tuple[float, float] = (20e-6, 31e-6)) -> list[FrameState]:
    """Independent random frames for accuracy tests (depth, position, trailing contact, fold).

    A fold (probability ``fold_fraction``) has its mouth either on the free surface
    just ahead of the leading contact line or under the sphere, an angle of 20-40°
    and a length drawn from ``fold_length_range_m``.
    """
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(n_frames):
        d = rng.uniform(*depth_range_m)
        xc = rng.uniform(*center_range_m)
        st = FrameState(center_x_m=xc, depth_m=d, a_trail_factor=rng.uniform(1.0, 1.12))
        if rng.random() < fold_fraction:
            a = np.sqrt(8.5e-6 * d)
            mouth = (xc + a + rng.uniform(0.2e-6, 1.0e-6) if rng.random() < 0.5
                     else xc + a * rng.uniform(-0.7, 0.9))
            st = replace(st, fold_length_m=rng.uniform(*fold_length_range_m),
                         fold_mouth_x_m=mouth, fold_angle_deg=rng.uniform(20, 40))
        states.append(st)
    return states


def make_stack(scene: Scene, states: Sequence[FrameState], seed: int
               ) -> tuple[np.ndarray, list[dict]]:
    """Render ``states`` into a ``(t, z, x)`` uint16 stack and per-frame truth."""
    rng = np.random.default_rng(seed)
    frames, truths = [], []
    for i, st in enumerate(states):
        img, truth = render_frame(scene, st, rng, i)
        frames.append(img)
        truths.append(truth)
    if not frames:
        return np.zeros((0, scene.nz, scene.nx), np.uint16), []
    return np.stack(frames), truths


def write_imagej_stack(path: Path, frames: np.ndarray, dx_m: float, dz_m: float,
                       frame_interval_s: float) -> Path:
    """Write a ``(t, z, x)`` stack as an ImageJ hyperstack TIFF (axes TYX, µm)."""
    import tifffile

    def writer(tmp: Path) -> None:
        tifffile.imwrite(tmp, frames, imagej=True,
                         resolution=(1e-6 / dx_m, 1e-6 / dz_m),
                         metadata={"axes": "TYX", "unit": "um", "finterval": frame_interval_s})

    return write_with(path, writer)


def _truth_doc(scene: Scene, truths: list[dict], dt: float, seed: int, name: str) -> str:
    doc = {"schema": TRUTH_SCHEMA, "name": name, "seed": seed, "frame_interval_s": dt,
           "scene": asdict(scene),
           "coordinates": "x from the first column centre; z actual (axial scale applied), "
                          "downward from the first row centre; m",
           "frames": truths}
    return json.dumps(doc, indent=1, sort_keys=True) + "\n"


def generate(out_dir: Path, seed: int) -> list[Path]:
    """Write the folding and non-folding sample stacks with their truth.

    Parameters
    ----------
    out_dir : Path
        Output folder.
    seed : int
        Seed; the two stacks use ``seed`` and ``seed + 1``.

    Returns
    -------
    list of Path
        The two TIFFs and the two truth files.
    """
    out_dir = Path(out_dir)
    written: list[Path] = []
    for k, (name, fold) in enumerate((("confocal_folding", True),
                                      ("confocal_nonfolding", False))):
        frames, truths = make_stack(SAMPLE_SCENE, drag_states(fold=fold), seed + k)
        tif = write_imagej_stack(out_dir / f"{name}.tif", frames, SAMPLE_SCENE.dx_m,
                                 SAMPLE_SCENE.dz_m, FRAME_INTERVAL_S)
        js = write_text(out_dir / f"{name}.tif.truth.json",
                        _truth_doc(SAMPLE_SCENE, truths, FRAME_INTERVAL_S, seed + k, name))
        written += [tif, js]
    return written
