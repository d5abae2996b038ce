"""Confocal stacks rendered from a folding fem result (tests/data/virtual_fold): the
per-frame fold truth is fem's, a self-contact shows as a dark line two skins thick, and
what the project's confocal analysis recovers (and does not) from the rendered frames."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from afmconfocal.virtual import MICROSCOPE, load_result
from afmconfocal.virtual.confocal import fold_truth, render_frame, render_stack

FOLD = Path(__file__).resolve().parents[1] / "data" / "virtual_fold"


@pytest.fixture(scope="module")
def result():
    return load_result(FOLD)


@pytest.fixture(scope="module")
def stack(result):
    frames, rows, dt = render_stack(result, np.random.default_rng(0), replace(MICROSCOPE, snr=16))
    return frames, pd.DataFrame(rows), dt


def test_virtual_fold_truth_is_fems_fold_size(result, stack):
    _, rows, dt = stack
    h = result.history
    assert dt == pytest.approx(0.5)
    at = np.interp(rows["fem_time_s"], h["time_s"], h["fold_size_m"])
    np.testing.assert_allclose(rows["fold_size_m"], at, atol=1e-12)
    # the fold geometry comes from fem's self-contact item replayed over the snapshots:
    # its fold is fem's (same size to float32 rounding of the stored displacements)
    np.testing.assert_allclose(rows["fold_replay_size_m"], at, atol=2e-9)
    assert rows["self_contact"].any() and rows["fold_detected"].any()
    counted = rows[rows["fold_detected"]]
    assert (counted["fold_size_m"] >= counted["fold_threshold_m"] - 1e-12).all()
    # mouth on the leading side (ahead of the probe), tip below the mouth
    assert (counted["fold_mouth_x_m"] > counted["center_x_m"]).all()
    assert (counted["fold_tip_z_m"] > counted["fold_mouth_z_m"]).all()


def _dye(obj: np.ndarray, m, q: np.ndarray) -> np.ndarray:
    """True where the noise-free object is dyed, at image points ``q`` (m)."""
    ss, f = m.supersample, m.axial_scale
    u = np.rint(q[..., 0] * ss / m.dx_m + 0.5 * (ss - 1)).astype(int)
    v = np.rint(q[..., 1] / f * ss / m.dz_m + 0.5 * (ss - 1)).astype(int)
    return obj[v, u] > 0


def test_virtual_self_contact_is_dark_by_its_two_skins(result):
    """The largest fold's self-contact line is closed (the two faces touch), so what makes
    it dark is the unlabelled skin of each face: dark along the line, dark up to the skin
    thickness beside it and dyed just beyond (on the face away from the neighbouring
    crease), for 0.1 and 0.2 µm skins."""
    snaps = result.snapshots()
    folds = fold_truth(result)
    found = [folds(sn.displacement) for sn in snaps]
    k = int(np.argmax([max((f["size_m"] for f in fo), default=0) for fo in found]))
    big = max(found[k], key=lambda f: f["size_m"])
    assert big["size_m"] > 1e-6
    frac = np.linspace(0.5, 0.9, 5)[:, None]  # the closed part, off the free surface
    side = None
    for skin in (0.1e-6, 0.2e-6):
        m = replace(MICROSCOPE, skin_thickness_m=skin)
        _, geo = render_frame(result, snaps[k], 0.0, np.random.default_rng(0), m)
        to_image, obj = geo["to_image"], geo["object"]
        mouth, tip = to_image(big["mouth"]), to_image(big["tip"])
        axis = (tip - mouth) / np.hypot(*(tip - mouth))
        line = mouth + frac * (tip - mouth)
        if side is None:  # the face with bulk dye beyond it
            n = np.array([-axis[1], axis[0]])
            side = n if _dye(obj, m, line + 0.45e-6 * n).all() else -n
            assert _dye(obj, m, line + 0.45e-6 * side).all()
        assert not _dye(obj, m, line).any()
        # within a supersampled pixel (0.05 µm in x, 0.08 µm in actual z) of the skin
        assert not _dye(obj, m, line + (skin - 0.05e-6) * side).any()
        assert _dye(obj, m, line + (skin + 0.1e-6) * side).all()


def test_virtual_stack_snr_and_probe_position(result, stack):
    from afmconfocal.confocal import analyse_record
    from afmconfocal.io.stack import Stack

    frames, rows, dt = stack
    st = Stack(frames=frames, pixel_size_x_m=MICROSCOPE.dx_m, pixel_size_z_m=MICROSCOPE.dz_m,
               frame_times_s=np.arange(len(frames)) * dt)
    est = analyse_record(st, radius=result.radius_m).table
    assert np.median(est["snr"]) == pytest.approx(16, rel=0.2)
    assert np.median(np.abs(est["center_x_m"] - rows["center_x_m"])) < 0.1e-6
    # the sphere's bottom sits on the dye boundary, one unlabelled skin below the sphere
    bottom = est["center_z_m"] - rows["center_z_m"] - MICROSCOPE.skin_thickness_m
    assert np.median(np.abs(bottom)) < 0.05e-6


@pytest.mark.xfail(strict=True, reason="known: the estimator does not find fem's 1.0-1.3 um "
                   "folds (closed slits at the meniscus) on rendered frames even at SNR 16; "
                   "docs/notes/virtual.md")
def test_virtual_fold_found_by_the_estimator(result, stack):
    from afmconfocal.confocal import analyse_record
    from afmconfocal.io.stack import Stack

    frames, rows, dt = stack
    st = Stack(frames=frames, pixel_size_x_m=MICROSCOPE.dx_m, pixel_size_z_m=MICROSCOPE.dz_m,
               frame_times_s=np.arange(len(frames)) * dt)
    est = analyse_record(st, radius=result.radius_m).table
    counted = rows["fold_detected"].to_numpy(bool)
    assert est["fold_detected"].to_numpy(bool)[counted].mean() >= 0.95


@pytest.mark.xfail(strict=True, reason="known: a plane-strain incompressible substrate lifts "
                   "and piles up its free surface across the field of view (no undisturbed "
                   "surface in view), so the 1/r far-field fit misplaces the reference; "
                   "docs/notes/virtual.md")
def test_virtual_stack_depth_within_50nm(result, stack):
    from afmconfocal.confocal import analyse_record
    from afmconfocal.io.stack import Stack

    frames, rows, dt = stack
    st = Stack(frames=frames, pixel_size_x_m=MICROSCOPE.dx_m, pixel_size_z_m=MICROSCOPE.dz_m,
               frame_times_s=np.arange(len(frames)) * dt)
    est = analyse_record(st, radius=result.radius_m).table
    assert np.median(np.abs(est["depth_m"] - rows["depth_m"])) < 0.05e-6
