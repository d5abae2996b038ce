"""The LIF fallback of issue 7: an x-z-t scan exported from Fiji the way Bio-Formats opens it.

No real Leica file can be fetched here, so the LIF path is also checked on the TIFF a lab
gets when it opens the .lif in Fiji (Bio-Formats) and saves it as TIFF
(``docs/../shared/reference/confocal.md`` §2.1): Bio-Formats' LIF reader swaps Y and Z
for an x-z scan ("XZ scan - swap Y and Z"), so the scan becomes an XY time series whose
*rows are z*; the pixel size is ``Length / (N − 1)`` from the LIF DimensionDescription;
ImageJ writes a big-endian hyperstack with the z step in ``YResolution`` (unit
``micron``), the frame interval in ``finterval`` and a ``spacing`` that is not the z
pixel. Here a synthetic x-z-t scan with known geometry (the project's renderer) is
written that way with tifffile and read back: pixel sizes, frame times and orientation
are asserted numerically, and the sphere and depth found in it against the truth.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import tifffile

from afmconfocal.confocal.pipeline import analyse_record
from afmconfocal.io import load_stack
from afmconfocal.synth.confocal_render import Scene
from afmconfocal.synth.confocal_stacks import drag_states, make_stack

# LIF DimensionDescription of the scan (DimID 1 = x, 3 = z, 4 = t): N and Length
N_X, N_Z, N_T = 200, 110, 5
LENGTH_X_M = 0.2e-6 * (N_X - 1)          # Bio-Formats: pixel = Length / (N − 1)
LENGTH_Z_M = 0.2e-6 * (N_Z - 1)
LENGTH_T_S = 0.53 * (N_T - 1)            # FrameTime 0.53 s (readlif's xz-example)
AXIAL = 1.642


def _fiji_tiff(path: Path, frames: np.ndarray) -> None:
    """Write ``(t, z, x)`` frames as Fiji's "Save As > Tiff" does for a Bio-Formats LIF xzt."""
    dx_um = LENGTH_X_M * 1e6 / (N_X - 1)
    dz_um = LENGTH_Z_M * 1e6 / (N_Z - 1)
    dt = LENGTH_T_S / (N_T - 1)
    # ImageJ: big-endian; T as frames, z stored as the image Y axis (rows), x as X
    tifffile.imwrite(path, frames, imagej=True, byteorder=">",
                     resolution=(1.0 / dx_um, 1.0 / dz_um),
                     metadata={"axes": "TYX", "unit": "micron", "finterval": dt,
                               "spacing": 1.0, "loop": False})


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    scene = replace(Scene(), nx=N_X, nz=N_Z, snr=16.0, surface_z_m=20e-6)
    states = [replace(s, center_x_m=20e-6 + 0.04e-6 * i)
              for i, s in enumerate(drag_states(N_T, fold=False, depth_m=2.5e-6))]
    frames, truth = make_stack(scene, states, seed=4)
    d = tmp_path_factory.mktemp("fiji")
    up, down = d / "xzt_fiji.tif", d / "xzt_fiji_flipped.tif"
    _fiji_tiff(up, frames)
    _fiji_tiff(down, frames[:, ::-1, :])   # FlipY / an inverted stand: PDMS on top
    return frames, truth, up, down


def test_pixel_sizes_frame_times_and_axes(scan) -> None:
    frames, _, up, _ = scan
    with tifffile.TiffFile(up) as tf:       # the file really is what Fiji writes
        assert tf.byteorder == ">" and tf.is_imagej
        assert tf.imagej_metadata["frames"] == N_T and tf.imagej_metadata["unit"] == "micron"
    s = load_stack(up)
    assert s.metadata["format"] == "imagej-tiff"
    assert s.frames.shape == (N_T, N_Z, N_X)               # (t, z, x): rows are z
    np.testing.assert_array_equal(s.frames, frames)        # not transposed, not flipped
    assert s.pixel_size_x_m == pytest.approx(LENGTH_X_M / (N_X - 1), rel=1e-6)
    assert s.pixel_size_z_m == pytest.approx(LENGTH_Z_M / (N_Z - 1), rel=1e-6)
    np.testing.assert_allclose(s.frame_times_s, np.arange(N_T) * LENGTH_T_S / (N_T - 1),
                               rtol=1e-9, atol=1e-12)
    assert s.orientation.z_stored_as == "Y"
    assert not s.orientation.flip_z and not s.orientation.flip_x   # TIFF declares none
    assert "imagej_spacing_note" in s.metadata             # spacing = 1 ignored, YResolution used


@pytest.mark.parametrize("which", ["up", "down"])
def test_sphere_and_depth_in_the_exported_scan(scan, which: str) -> None:
    frames, truth, up, down = scan
    s = load_stack(up if which == "up" else down)
    res = analyse_record(s, radius=8.5e-6, axial_scale=AXIAL, mode="fast", track="none")
    tab = res.table
    # the air side is found from the image: the flipped export is turned back
    assert all(r.flipped == (which == "down") for r in res.frames)
    depth = tab["depth_m"].to_numpy()
    true_depth = np.array([t["depth_m"] for t in truth])
    np.testing.assert_allclose(depth, true_depth, atol=0.04e-6)    # 7-24 nm here
    cx = tab["center_x_m"].to_numpy()
    np.testing.assert_allclose(cx, [t["center_x_m"] for t in truth], atol=0.03e-6)  # ≤ 8 nm
    # the z of the sphere centre counts from the air-side row, in actual (scaled) metres
    cz = tab["center_z_m"].to_numpy()
    np.testing.assert_allclose(cz, [t["center_z_m"] for t in truth], atol=0.04e-6)  # ≤ 22 nm
    assert (tab["flags"] == "").all()
