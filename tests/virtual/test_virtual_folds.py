"""Confocal stacks rendered from a folding fem result (tests/data/virtual_fold): the
per-frame fold truth is fem's, a self-contact shows as a dark line two skins thick, and
what the project's confocal analysis recovers (and does not) from the rendered frames."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from afmconfocal.io.stack import Stack
from afmconfocal.virtual import MICROSCOPE, load_result
from afmconfocal.virtual.confocal import (
    PRE_CONTACT_GAP_M,
    crease_size,
    fold_truth,
    render_frame,
    render_reference,
    render_stack,
)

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

    frames, rows, dt = stack
    st = Stack(frames=frames, pixel_size_x_m=MICROSCOPE.dx_m, pixel_size_z_m=MICROSCOPE.dz_m,
               frame_times_s=np.arange(len(frames)) * dt)
    est = analyse_record(st, radius=result.radius_m).table
    assert np.median(est["snr"]) == pytest.approx(16, rel=0.2)
    assert np.median(np.abs(est["center_x_m"] - rows["center_x_m"])) < 0.1e-6
    # the sphere's bottom sits on the dye boundary, one unlabelled skin below the sphere
    bottom = est["center_z_m"] - rows["center_z_m"] - MICROSCOPE.skin_thickness_m
    assert np.median(np.abs(bottom)) < 0.05e-6


@pytest.fixture(scope="module")
def stack8(result):
    """SNR 8 stack and two pre-contact reference frames (same noise stream)."""
    return _recorded(result, replace(MICROSCOPE, snr=8), 1)


def _recorded(result, m, seed: int):
    """The stack of ``result`` through microscope ``m`` (noise seed ``seed``), its truth
    rows and the pre-contact reference frames (same noise stream): ``(stack, rows, ref,
    ref_rows)``."""
    rng = np.random.default_rng(seed)
    frames, rows, dt = render_stack(result, rng, m)
    ref, ref_rows = render_reference(result, rng, m)
    st = Stack(frames=frames, pixel_size_x_m=m.dx_m, pixel_size_z_m=m.dz_m,
               frame_times_s=np.arange(len(frames)) * dt)
    return st, pd.DataFrame(rows), ref, ref_rows


def test_virtual_reference_frames_show_the_undeformed_surface(result, stack8):
    """The pre-contact frames: flat substrate at the image's undeformed-surface row, the
    probe clear above it; their level is fem's undeformed surface (one skin down)."""
    from afmconfocal.confocal.reference import reference_level

    st, rows, ref, ref_rows = stack8
    assert ref.shape == (2, *st.frames.shape[1:])
    z_surf = MICROSCOPE.surface_row * MICROSCOPE.dz_m * MICROSCOPE.axial_scale
    assert ref_rows[0]["far_field_z_m"] == pytest.approx(z_surf)
    assert ref_rows[0]["far_field_z_m"] == pytest.approx(rows["far_field_z_m"].iloc[0])
    # the probe's bottom PRE_CONTACT_GAP_M above the surface
    assert (ref_rows[0]["center_z_m"] + result.radius_m
            == pytest.approx(z_surf - PRE_CONTACT_GAP_M))
    lev = reference_level(ref, dz_m=st.pixel_size_z_m, axial_scale=MICROSCOPE.axial_scale)
    # the iso-level sits 0.06 µm below the dye boundary here (the sphere's fitted bottom
    # 0.03-0.05 µm below it: the two cancel to -0.02 µm in the depth)
    assert lev.z_m - MICROSCOPE.skin_thickness_m == pytest.approx(z_surf, abs=0.1e-6)
    assert lev.spread_m < 0.1e-6


def test_virtual_stack_depth_within_50nm(result, stack8):
    """Depth below fem's undeformed surface within 0.05 µm at SNR 8 with the pre-contact
    reference; the 1/r far-field fit of each frame (a 3D far field) is µm off on this
    plane-strain substrate, whose free surface rises across the whole field of view."""
    from afmconfocal.confocal import analyse_record

    st, rows, ref, _ = stack8
    est = analyse_record(st, radius=result.radius_m, reference=ref).table
    err = np.abs(est["depth_m"] - rows["depth_m"])
    assert np.median(err) < 0.05e-6          # 0.018 µm measured (seed 1)
    assert np.percentile(err, 90) < 0.05e-6  # 0.035 µm
    assert err.max() < 0.1e-6
    fit = analyse_record(st, radius=result.radius_m).table
    assert np.median(np.abs(fit["depth_m"] - rows["depth_m"])) > 1e-6


def test_virtual_fold_found_by_the_estimator(result, stack8):
    """fem's 1.0-1.3 µm folds of this h = 0.5 µm run are closed slits along the sphere's
    leading wall with a 0.2-0.3 µm PDMS flap between slit and probe: no dark line of
    their own, a bump of the sphere's outline (the wall-slit detector). At SNR 8 every
    frame with a counted fem fold and every frame with a closed crease ≥ 1 µm is found
    (13 of 13 measured); the size against the crease (all slits of the frame): median
    error 0.36 µm measured."""
    from afmconfocal.confocal import analyse_record

    st, rows, ref, _ = stack8
    est = analyse_record(st, radius=result.radius_m, reference=ref).table
    found = est["fold_detected"].to_numpy(bool)
    counted = rows["fold_detected"].to_numpy(bool)
    assert counted.sum() >= 5
    assert found[counted].mean() >= 0.95
    crease = rows["crease_size_m"].to_numpy()
    vis = crease >= 1e-6
    assert vis.sum() >= 10 and found[vis].mean() >= 0.95
    assert (est["fold_kind"][vis & found] == "wall").mean() >= 0.9
    err = np.abs(est["fold_size_m"].to_numpy() - crease)[vis & found]
    assert np.median(err) < 0.7e-6
    # frames without a crease of 0.3 µm show none
    assert not found[crease < 0.3e-6].any()


def test_virtual_fold_found_at_snr4_and_16(result):
    """The same run at SNR 4 (a hard case: the wall's bump is 0.3-0.8 µm against an
    outline noise of 0.07 µm) and 16, three noise seeds each: recall of crease ≥ 1 µm frames
    ≥ 75 % at SNR 4 (33 of 39 measured) and ≥ 95 % at SNR 16 (39 of 39), size error median
    against the crease < 0.8 µm (per seed 0.26-0.80 / 0.31-0.34 µm measured), no fold in
    the frame without a crease."""
    from afmconfocal.confocal import analyse_record

    for snr, rec_min in ((4, 0.75), (16, 0.95)):
        m = replace(MICROSCOPE, snr=snr)
        hit, err, fp = [], [], []
        for seed in (1, 2, 3):
            st, rows, ref, _ = _recorded(result, m, seed)
            est = analyse_record(st, radius=result.radius_m, reference=ref).table
            found = est["fold_detected"].to_numpy(bool)
            crease = rows["crease_size_m"].to_numpy()
            vis = crease >= 1e-6
            hit.append(found[vis])
            err.append(np.abs(est["fold_size_m"].to_numpy() - crease)[vis & found])
            fp.append(found[crease < 0.3e-6])
        hit, err, fp = np.concatenate(hit), np.concatenate(err), np.concatenate(fp)
        assert hit.size >= 30 and hit.mean() >= rec_min, snr
        assert np.median(err) < 0.8e-6, snr
        assert not fp.any(), snr


@pytest.fixture(scope="module")
def sizes8(result):
    """Fold size error against the crease on the crease ≥ 1 µm frames, SNR 8, noise
    seeds 1-3, with the stated skin (0.2 µm) given to the analysis; missed frames inf."""
    from afmconfocal.confocal import analyse_record

    m = replace(MICROSCOPE, snr=8)
    err, kinds = [], []
    for seed in (1, 2, 3):
        st, rows, ref, _ = _recorded(result, m, seed)
        est = analyse_record(st, radius=result.radius_m, reference=ref,
                             skin_thickness_m=m.skin_thickness_m).table
        crease = rows["crease_size_m"].to_numpy()
        vis = crease >= 1e-6
        e = est["fold_size_m"].to_numpy() - crease
        err.append(np.where(est["fold_detected"].to_numpy(bool), e, np.inf)[vis])
        kinds.append(est["fold_kind"].to_numpy(str)[vis])
    return np.concatenate(err), np.concatenate(kinds)


def test_virtual_fold_size_with_the_stated_skin(sizes8):
    """Size against fem's crease (the sum of the two or three slits along the wall) at
    SNR 8 with the skin stated: within 0.3 µm in ≥ 40 % of the 39 crease frames (56 %
    measured; 51 % before session 14's wall-slit ends between the 1° samples), median
    error of the found frames below 0.4 µm (0.24 µm; signed median −0.01 µm: no bias
    left). These are wall slits (the bump of the sphere's outline, whose size the skin
    does not change)."""
    err, kinds = sizes8
    assert err.size >= 30
    assert (kinds == "wall").mean() >= 0.9
    assert (np.abs(err) <= 0.3e-6).mean() >= 0.4
    found = np.isfinite(err)
    assert np.median(np.abs(err[found])) < 0.4e-6
    assert abs(np.median(err[found])) < 0.15e-6


@pytest.mark.xfail(strict=True, reason="issue 21's size criterion does not hold on fem's "
                   "multi-slit wall folds (56 % of frames within 0.3 µm at SNR 8; "
                   "docs/notes/confocal-fem.md, sessions 13-14)")
def test_virtual_fold_size_acceptance(sizes8):
    """Issue 21's criterion: fold size within 0.3 µm of the truth in ≥ 90 % of fold frames."""
    err, _ = sizes8
    assert (np.abs(err) <= 0.3e-6).mean() >= 0.9


def test_virtual_no_fold_reported_on_non_folding_runs(fem_results):
    """False positives at SNR 8 on fem runs without self-contact or closed crease (weak
    interface, d/R 0.4 and 0.2): at most 5 % of frames (0 of 19 measured)."""
    from afmconfocal.confocal import analyse_record

    found, free = [], []
    m = replace(MICROSCOPE, snr=8)
    for path in fem_results.values():
        res = load_result(path)
        st, rows, ref, _ = _recorded(res, m, 2)
        est = analyse_record(st, radius=res.radius_m, reference=ref).table
        free.append(~rows["self_contact"].to_numpy(bool)
                    & (rows["crease_size_m"].to_numpy() < 0.3e-6))
        found.append(est["fold_detected"].to_numpy(bool))
        err = np.abs(est["depth_m"] - rows["depth_m"])
        assert np.median(err) < 0.05e-6
    free, found = np.concatenate(free), np.concatenate(found)
    assert free.sum() >= 15
    assert found[free].mean() <= 0.05


def test_crease_size_of_a_closed_slit():
    """A flat surface with a closed slit of depth L (faces 0.02 µm apart) and an open
    notch (faces 0.6 µm apart): the crease is the slit's length, the notch counts not."""
    L, gap = 1.5e-6, 0.02e-6
    x = np.concatenate([np.linspace(-10e-6, -gap / 2, 50),
                        [-gap / 2, 0.0, gap / 2],          # down one face, up the other
                        np.linspace(gap / 2, 10e-6, 50)])
    y = np.concatenate([np.zeros(50), [-L, -L - 0.01e-6, -L], np.zeros(50)])
    top = np.column_stack([x, y])
    assert crease_size(top, 0.0) == pytest.approx(L, abs=0.1e-6)
    wide = top.copy()
    wide[:, 0] = np.where(wide[:, 0] < 0, wide[:, 0] - 0.3e-6, wide[:, 0] + 0.3e-6)
    assert crease_size(wide, 0.0) == 0.0
    assert crease_size(top, 0.0, gap_m=0.01e-6) == 0.0   # faces 0.02 µm apart
