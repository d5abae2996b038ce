"""Hard cases: shallow contact, sphere at the edge, no sphere, saturation, empty stack,
wrong axial scale (self-calibration flags it), reflective rim, low signal."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest

from afmconfocal.cli import main
from afmconfocal.confocal import analyse_frame, analyse_record
from afmconfocal.io.stack import finish_stack
from afmconfocal.synth.confocal_render import FrameState, Scene, render_frame
from afmconfocal.synth.confocal_stacks import drag_states, make_stack

SC = Scene()
R = 8.5e-6


def _run(state: FrameState, scene: Scene = SC, seed: int = 0, **kw):
    img, truth = render_frame(scene, state, np.random.default_rng(seed), 0)
    res = analyse_frame(img, 0, dx_m=scene.dx_m, dz_m=scene.dz_m, axial_scale=scene.axial_scale,
                        radius_m=R, **kw)
    return res, truth


def test_shallow_contact_d_over_R_0p03() -> None:
    d = 0.03 * R
    errs = []
    for seed in range(6):
        res, truth = _run(FrameState(center_x_m=25e-6, depth_m=d), seed=seed)
        assert "no_sphere" not in res.flags
        errs.append([res.center_z_m - truth["center_z_m"], res.depth_m - truth["depth_m"],
                     res.center_x_m - truth["center_x_m"]])
    e = np.array(errs)
    # measured: bottom within 0.05 µm, depth biased +0.05 µm (sd 0.03), x ± 0.2 µm
    assert np.max(np.abs(e[:, 0])) < 0.08e-6
    assert abs(np.mean(e[:, 1])) < 0.08e-6 and np.max(np.abs(e[:, 1])) < 0.12e-6
    assert np.max(np.abs(e[:, 2])) < 0.4e-6


@pytest.mark.parametrize("xc", [-2e-6, 1e-6, 49e-6])
def test_sphere_touching_the_image_edge_is_flagged(xc: float) -> None:
    res, truth = _run(FrameState(center_x_m=xc, depth_m=2e-6))
    assert "sphere_at_edge" in res.flags


def test_sphere_half_out_of_the_frame_still_measured() -> None:
    res, truth = _run(FrameState(center_x_m=1e-6, depth_m=2e-6))
    assert abs(res.depth_m - truth["depth_m"]) < 0.1e-6


def test_frame_without_sphere() -> None:
    res, _ = _run(FrameState(sphere=False))
    assert "no_sphere" in res.flags
    assert not res.fold.detected


def test_saturated_frame_is_flagged() -> None:
    res, truth = _run(FrameState(depth_m=2e-6), scene=replace(SC, saturation=140))
    assert "saturated" in res.flags
    res2, _ = _run(FrameState(depth_m=2e-6))
    assert "saturated" not in res2.flags


def test_low_signal_is_flagged() -> None:
    res, _ = _run(FrameState(depth_m=2e-6), scene=replace(SC, snr=1.5))
    assert "low_signal" in res.flags


def test_reflective_rim_with_its_thickness() -> None:
    scene = replace(SC, rim=True)
    res, truth = _run(FrameState(depth_m=2e-6), scene=scene, rim_thickness_m=scene.rim_thickness_m)
    assert abs(res.depth_m - truth["depth_m"]) < 0.05e-6
    assert abs(res.center_z_m - truth["center_z_m"]) < 0.05e-6


def test_empty_stack_cli_exit_2(tmp_path: Path, capsys) -> None:
    p = tmp_path / "empty.h5"
    with h5py.File(p, "w") as h5:
        ds = h5.create_dataset("frames", data=np.zeros((0, 8, 8), np.uint16))
        ds.attrs["pixel_size_x_m"] = 1e-7
        ds.attrs["pixel_size_z_m"] = 1e-7
    assert main(["confocal", str(p), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "empty.h5" in err[0]


def test_wrong_axial_scale_is_flagged_by_self_calibration() -> None:
    frames, _ = make_stack(SC, drag_states(8, fold=False), seed=3)
    stack = finish_stack(frames, path=None, pixel_size_x_m=SC.dx_m, pixel_size_z_m=SC.dz_m,
                         frame_interval_s=0.5)
    right = analyse_record(stack, radius=R, axial_scale=SC.axial_scale)
    assert not right.calibration.mismatch
    assert right.calibration.estimated == pytest.approx(SC.axial_scale, rel=0.05)
    wrong = analyse_record(stack, radius=R, axial_scale=1.41)
    assert wrong.calibration.mismatch
    assert wrong.calibration.estimated == pytest.approx(SC.axial_scale, rel=0.08)
    assert wrong.table["flags"].str.contains("axial_scale_mismatch").all()


def test_free_radius_mode_without_known_radius() -> None:
    img, truth = render_frame(SC, FrameState(depth_m=3.4e-6), np.random.default_rng(4), 0)
    res = analyse_frame(img, 0, dx_m=SC.dx_m, dz_m=SC.dz_m, axial_scale=SC.axial_scale,
                        radius_m=None)
    assert "no_sphere" not in res.flags
    assert res.radius_m == pytest.approx(R, rel=0.1)
    assert abs(res.depth_m - truth["depth_m"]) < 0.1e-6


def test_frame_stored_upside_down_is_turned_air_side_up() -> None:
    img, truth = render_frame(SC, FrameState(depth_m=2e-6), np.random.default_rng(6), 0)
    kw = {"dx_m": SC.dx_m, "dz_m": SC.dz_m, "axial_scale": SC.axial_scale, "radius_m": R}
    up = analyse_frame(img, 0, **kw)
    down = analyse_frame(img[::-1], 0, **kw)
    assert down.flipped and not up.flipped
    assert down.depth_m == pytest.approx(up.depth_m, abs=1e-12)
