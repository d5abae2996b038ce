"""Depth from pre-contact reference frames (``analyse_record(reference=...)``), on the
project's own renderer (:mod:`afmconfocal.synth.confocal_render`): the reference level
is the far-field surface the renderer places, and the depth measured from it is the
rendered depth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from afmconfocal.confocal import analyse_record
from afmconfocal.confocal.reference import reference_level
from afmconfocal.io.stack import Stack
from afmconfocal.synth.confocal_render import FrameState, Scene, render_frame


def _frames(scene, states, seed):
    rng = np.random.default_rng(seed)
    out = [render_frame(scene, st, rng, 0) for st in states]
    return np.stack([o[0] for o in out]), [o[1] for o in out]


@pytest.mark.parametrize("surface_um", [22.0, 24.13])
def test_reference_level_is_the_rendered_surface(surface_um):
    scene = replace(Scene(), snr=8.0, surface_z_m=surface_um * 1e-6)
    ref, _ = _frames(scene, [FrameState(sphere=False)] * 2, 3)
    lev = reference_level(ref, dz_m=scene.dz_m, axial_scale=scene.axial_scale)
    assert lev.n_frames == 2 and lev.n_columns == 2 * scene.nx
    # the 0.5 iso-level of a symmetric PSF edge is the surface; noise-limited to ~0.01 µm
    assert lev.z_m == pytest.approx(scene.surface_z_m, abs=0.02e-6)
    assert lev.spread_m < 0.1e-6
    # one 2D frame works too
    one = reference_level(ref[0], dz_m=scene.dz_m, axial_scale=scene.axial_scale)
    assert one.n_frames == 1 and one.z_m == pytest.approx(lev.z_m, abs=0.03e-6)


def test_depth_from_reference_frames_matches_the_rendered_depth():
    scene = replace(Scene(), snr=8.0)
    depths = np.linspace(1.0e-6, 3.4e-6, 8)
    states = [FrameState(center_x_m=22e-6 + 0.4e-6 * i, depth_m=d) for i, d in enumerate(depths)]
    frames, truth = _frames(scene, states, 5)
    ref, _ = _frames(scene, [FrameState(sphere=False)] * 2, 6)
    st = Stack(frames=frames, pixel_size_x_m=scene.dx_m, pixel_size_z_m=scene.dz_m,
               frame_times_s=np.arange(len(frames), dtype=float),
               metadata={"axial_scale": scene.axial_scale})
    an = analyse_record(st, radius=scene.radius_m, reference=ref)
    err = an.table["depth_m"].to_numpy() - np.array([t["depth_m"] for t in truth])
    assert np.median(np.abs(err)) < 0.05e-6
    assert np.max(np.abs(err)) < 0.08e-6
    assert an.reference is not None and an.reference.n_frames == 2
    assert (an.table["far_field_z_m"] == an.reference.z_m).all()
    assert not an.table["flags"].str.contains("far_field_fallback").any()
    # a level given directly is used as it is: the depth moves by the level's change
    an2 = analyse_record(st, radius=scene.radius_m, reference=an.reference.z_m - 0.5e-6)
    np.testing.assert_allclose(an2.table["depth_m"], an.table["depth_m"] + 0.5e-6, atol=1e-12)
    # the reference as a Stack
    rs = Stack(frames=ref, pixel_size_x_m=scene.dx_m, pixel_size_z_m=scene.dz_m,
               frame_times_s=np.arange(2, dtype=float))
    an3 = analyse_record(st, radius=scene.radius_m, reference=rs)
    np.testing.assert_allclose(an3.table["depth_m"], an.table["depth_m"], atol=1e-12)


def test_bad_reference_is_a_clear_error():
    scene = Scene()
    frames, _ = _frames(scene, [FrameState()], 1)
    st = Stack(frames=frames, pixel_size_x_m=scene.dx_m, pixel_size_z_m=scene.dz_m,
               frame_times_s=np.zeros(1))
    with pytest.raises(ValueError, match="shape"):
        analyse_record(st, radius=scene.radius_m, reference=frames[:, :64])
    with pytest.raises(ValueError, match="finite"):
        analyse_record(st, radius=scene.radius_m, reference=float("nan"))
    with pytest.raises(ValueError, match="no substrate surface"):
        analyse_record(st, radius=scene.radius_m, reference=np.zeros_like(frames))
    other = Stack(frames=frames, pixel_size_x_m=scene.dx_m, pixel_size_z_m=2 * scene.dz_m,
                  frame_times_s=np.zeros(1))
    with pytest.raises(ValueError, match="z step"):
        analyse_record(st, radius=scene.radius_m, reference=other)


def test_analyse_stack_reads_the_reference_file(tmp_path):
    from afmconfocal.confocal import analyse_stack
    from afmconfocal.synth.confocal_stacks import write_imagej_stack

    scene = replace(Scene(), snr=8.0, axial_scale=1.642)
    frames, truth = _frames(scene, [FrameState(depth_m=2.0e-6), FrameState(depth_m=3.0e-6)], 7)
    ref, _ = _frames(scene, [FrameState(sphere=False)] * 2, 8)
    write_imagej_stack(tmp_path / "stack.tif", frames, scene.dx_m, scene.dz_m, 1.0)
    write_imagej_stack(tmp_path / "reference.tif", ref, scene.dx_m, scene.dz_m, 1.0)
    df = analyse_stack(tmp_path / "stack.tif", radius=scene.radius_m,
                       reference=tmp_path / "reference.tif")
    err = df["depth_m"].to_numpy() - [t["depth_m"] for t in truth]
    assert np.max(np.abs(err)) < 0.08e-6
    lev = reference_level(ref, dz_m=scene.dz_m, axial_scale=1.642)
    # the level of the reference file (its pixel sizes go through the TIFF's µm metadata)
    np.testing.assert_allclose(df["far_field_z_m"], lev.z_m, atol=0.01e-6)
    assert df["far_field_z_m"].nunique() == 1
