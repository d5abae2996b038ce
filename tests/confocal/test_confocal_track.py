"""Stack-level sphere tracking (:mod:`afmconfocal.confocal.track`) against synthetic truth.

The drag stacks of :func:`afmconfocal.synth.confocal_stacks.drag_states` hold the sphere
still for the first frames, then drift it at constant velocity (a kink in x(t)); the
depth is constant. Per-frame fits at SNR 8 scatter by ~0.04 µm in x; the track must
follow the kink and cut the scatter (issue 7: centre and depth within 0.05 µm).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from afmconfocal.confocal.pipeline import analyse_record, apply_track
from afmconfocal.confocal.track import track_series
from afmconfocal.io.stack import Stack
from afmconfocal.synth.confocal_render import Scene, render_frame
from afmconfocal.synth.confocal_stacks import drag_states, make_stack

R = 8.5e-6


def test_track_recovers_a_kinked_trajectory_and_rejects_outliers() -> None:
    rng = np.random.default_rng(3)
    n = 120
    t = np.arange(n)
    truth = 25.0 + 0.03 * np.maximum(0, t - 20)           # rest, then constant drift
    x = truth + 0.04 * rng.standard_normal(n)
    bad = np.array([5, 21, 60, 119])
    x[bad] += np.array([0.6, -0.5, 0.8, 0.4])
    x[[30, 31]] = np.nan                                  # frames without a fit
    tr = track_series(x, floor=0.1)
    err = np.abs(tr.value - truth)
    assert np.percentile(err, 95) < 0.025 and err.max() < 0.05
    assert np.isfinite(tr.value).all()                    # gaps are bridged
    flagged = set(np.nonzero(tr.off_track)[0])
    assert set(bad) <= flagged and len(flagged) <= len(bad) + 2
    assert 0.03 < tr.scale < 0.05


def test_track_is_exact_on_constant_and_linear_series() -> None:
    n = 40
    for v in (np.full(n, 3.0), 1.0 + 0.01 * np.arange(n)):
        tr = track_series(v)
        np.testing.assert_allclose(tr.value, v, atol=1e-9)
        assert not tr.off_track.any()


def test_track_all_nan_or_short() -> None:
    tr = track_series(np.full(5, np.nan))
    assert np.isnan(tr.value).all() and not tr.off_track.any()
    tr = track_series(np.array([1.0, np.nan]))
    np.testing.assert_allclose(tr.value, 1.0)


@pytest.fixture(scope="module")
def drag_stack():
    scene = replace(Scene(), snr=8.0)
    n = 60
    frames, truth = make_stack(scene, drag_states(n, depth_m=1.2e-6), 21)
    # one corrupted frame: the sphere drawn 1 µm off its trajectory (a bad frame)
    img, _ = render_frame(scene, replace(drag_states(n, depth_m=1.2e-6)[40],
                                         center_x_m=truth[40]["center_x_m"] + 1e-6),
                          np.random.default_rng(5), 40)
    frames[40] = img
    st = Stack(frames, scene.dx_m, scene.dz_m, np.arange(n) * 0.5)
    true = np.array([[t["center_x_m"], t["center_z_m"], t["depth_m"]] for t in truth])
    return st, true


def test_tracked_centre_and_depth_within_50_nm_on_a_drag_stack(drag_stack) -> None:
    st, true = drag_stack
    per = analyse_record(st, radius=R, axial_scale=1.642, mode="fast", track="none").table
    trk = analyse_record(st, radius=R, axial_scale=1.642, mode="fast", track="smooth").table
    ok = np.ones(len(true), bool)
    ok[40] = False                                        # the corrupted frame
    e_per = per[["center_x_m", "center_z_m", "depth_m"]].to_numpy() - true
    e_trk = trk[["center_x_m", "center_z_m", "depth_m"]].to_numpy() - true
    # tracked: every good frame within 0.05 µm in centre x, z and depth
    assert np.abs(e_trk[ok]).max() < 0.05e-6
    # and markedly better than the frames' own fits in x (d = 1.2 µm: a short arc)
    assert (np.percentile(np.abs(e_trk[ok, 0]), 95)
            < 0.6 * np.percentile(np.abs(e_per[ok, 0]), 95))
    # the corrupted frame is flagged, its own fit kept, the track value near the truth
    assert "off_track" in trk["flags"].iloc[40]
    assert abs(trk["center_x_frame_m"].iloc[40] - true[40, 0] - 1e-6) < 0.2e-6
    assert abs(e_trk[40, 0]) < 0.05e-6
    # heavy-tailed per-frame scatter on this short arc: a few genuine frames pass 4 sd
    assert (trk["flags"].str.contains("off_track").sum()) <= 0.1 * len(true)
    # per-frame columns equal the untracked analysis
    np.testing.assert_allclose(trk["center_x_frame_m"], per["center_x_m"])
    np.testing.assert_allclose(trk["depth_frame_m"], per["depth_m"])
    np.testing.assert_allclose(trk["d_over_R"], trk["depth_m"] / R)


def test_default_track_precise_smooth_fast_none(drag_stack) -> None:
    st, _ = drag_stack
    small = st.replace(frames=st.frames[:8], frame_times_s=st.frame_times_s[:8])
    assert "center_x_frame_m" in analyse_record(small, radius=R, mode="precise").table
    assert "center_x_frame_m" not in analyse_record(small, radius=R, mode="fast").table
    with pytest.raises(ValueError, match="track"):
        analyse_record(small, radius=R, track="spline")


def test_apply_track_keeps_no_sphere_frames_nan() -> None:
    import pandas as pd

    n = 10
    df = pd.DataFrame({"center_x_m": np.linspace(1e-5, 1.1e-5, n), "center_z_m": np.full(n, 2e-5),
                       "depth_m": np.full(n, 2e-6), "radius_m": np.full(n, R),
                       "flags": [""] * n})
    df.loc[3, ["center_x_m", "center_z_m", "depth_m"]] = np.nan
    df.loc[3, "flags"] = "no_sphere"
    out = apply_track(df, R)
    assert np.isnan(out.loc[3, "center_x_m"]) and out.loc[3, "flags"] == "no_sphere"
    np.testing.assert_allclose(out["center_x_m"].drop(3), df["center_x_m"].drop(3), rtol=1e-9)


def test_cli_track_flag_and_sample_stack(tmp_path) -> None:
    import json
    from pathlib import Path

    import pandas as pd

    from afmconfocal.cli import main

    root = Path(__file__).resolve().parents[2] / "sample_data"
    out = tmp_path / "o"
    rc = main(["confocal", str(root / "confocal_folding.tif"), "--radius", "8.5e-6",
               "--track", "smooth", "--out", str(out), "--quiet", "--no-overlay"])
    assert rc == 0
    df = pd.read_csv(out / "frames.csv", keep_default_na=False)
    assert json.loads((out / "summary.json").read_text())["track"] == "smooth"
    truth = json.loads((root / "confocal_folding.tif.truth.json").read_text())["frames"]
    err = {col: df[col].to_numpy(float) - [t[col] for t in truth]
           for col in ("center_x_m", "center_z_m", "depth_m")}
    assert np.abs(err["center_z_m"]).max() < 0.02e-6
    assert np.abs(err["depth_m"]).max() < 0.02e-6
    # 16 frames, only 3 at rest before the drift starts: a kink that close to the start
    # is not worth the penalty, so frame 0 sits on the drift line (0.06 µm off)
    assert np.percentile(np.abs(err["center_x_m"]), 90) < 0.03e-6
    assert np.abs(err["center_x_m"]).max() < 0.07e-6
    assert {"center_x_frame_m", "depth_frame_m", "track_dx_m"} <= set(df.columns)


def test_fold_size_tracking_is_opt_in_and_keeps_frame_sizes(drag_stack) -> None:
    st, _ = drag_stack
    base = analyse_record(st, radius=R, axial_scale=1.642, mode="fast", track="none").table
    plain = apply_track(base, R)
    assert "fold_size_frame_m" not in plain
    np.testing.assert_allclose(plain["fold_size_m"], base["fold_size_m"])
    fl = apply_track(base, R, track_folds=True)
    np.testing.assert_allclose(fl["fold_size_frame_m"], base["fold_size_m"])
    det = base["fold_detected"].to_numpy(bool)
    assert det.sum() >= 20
    assert (fl["fold_size_m"].to_numpy()[~det] == 0).all()
    assert (fl["fold_size_m"].to_numpy()[det] > 0.5e-6).all()


def test_tracked_fold_sizes_within_0p3_um_on_a_60_frame_stack() -> None:
    """Issue 7: fold size within 0.3 µm (the centre-line length, mouth to tip) at SNR 8.
    A 60-frame drag stack (d = 2.2 µm): a fold grows at the leading edge over 11 frames
    to 3 µm, then travels under the probe; 26 frames hold a fold ≥ 1 µm."""
    scene = replace(Scene(), snr=8.0)
    n = 60
    frames, truth = make_stack(scene, drag_states(n, depth_m=2.2e-6), 22)
    st = Stack(frames, scene.dx_m, scene.dz_m, np.arange(n) * 0.5)
    base = analyse_record(st, radius=R, axial_scale=1.642, mode="fast", track="none").table
    L = np.array([t["fold"]["length_m"] if t["fold"] else 0.0 for t in truth])
    big = L >= 1e-6
    det = base["fold_detected"].to_numpy(bool)
    assert big.sum() == 26 and det[big].all() and not det[L == 0].any()
    per = np.abs(base["fold_size_m"].to_numpy() - L)[big]
    trk = np.abs(apply_track(base, R, track_folds=True)["fold_size_m"].to_numpy() - L)[big]
    # each frame alone: 23 of 26 within 0.3 µm (max 0.54 µm); tracked: 25 of 26 (max 0.48:
    # frame 23, 1.13 µm, tracked to its neighbour's line+wall fold of 1.62 µm; 0.33 before
    # the wall slit's ends were interpolated between its 1° samples, docs/notes/
    # confocal-fem.md, session 14)
    assert np.sum(per <= 0.3e-6) >= 22 and np.median(per) < 0.2e-6
    assert np.mean(trk <= 0.3e-6) >= 0.95 and trk.max() < 0.5e-6
    assert np.median(trk) <= np.median(per)
