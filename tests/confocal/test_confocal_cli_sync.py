"""``afmconfocal confocal`` end to end, and the frame / force-record join (Fig. 2 states)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from afmconfocal.cli import main
from afmconfocal.confocal import label_states, sync_frames
from afmconfocal.confocal.pipeline import FRAME_COLUMNS, analyse_stack

ROOT = Path(__file__).resolve().parents[2]
FOLDING = ROOT / "sample_data" / "confocal_folding.tif"


def test_cli_writes_table_summary_and_overlays(tmp_path: Path) -> None:
    out = tmp_path / "out"
    rc = main(["confocal", str(FOLDING), "--radius", "8.5e-6", "--out", str(out), "--quiet"])
    assert rc == 0
    df = pd.read_csv(out / "frames.csv", keep_default_na=False)
    assert tuple(df.columns[:10]) == FRAME_COLUMNS
    assert len(df) == 16
    summary = json.loads((out / "summary.json").read_text())
    assert summary["axial_scale_mismatch"] is False
    assert summary["leading_side"] == "+x" and summary["frames_with_fold"] >= 5
    pngs = sorted(out.glob("overlay_*.png"))
    assert len(pngs) == 16 and pngs[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "overlay.gif").read_bytes()[:6] == b"GIF89a"


def test_cli_wrong_axial_scale_warns(tmp_path: Path, capsys) -> None:
    rc = main(["confocal", str(FOLDING), "--radius", "8.5e-6", "--axial-scale", "1.2",
               "--out", str(tmp_path / "o"), "--quiet", "--no-overlay"])
    assert rc == 0
    assert "axial scale" in capsys.readouterr().err
    df = pd.read_csv(tmp_path / "o" / "frames.csv", keep_default_na=False)
    assert df["flags"].str.contains("axial_scale_mismatch").all()


@pytest.mark.parametrize("content, needle", [(b"garbage", "not a confocal stack"),
                                             (None, "cannot read")])
def test_cli_bad_input_one_line_exit_2(tmp_path: Path, capsys, content, needle) -> None:
    p = tmp_path / "bad.tif"
    if content is not None:
        p.write_bytes(content)
    rc = main(["confocal", str(p), "--out", str(tmp_path / "o"), "--quiet"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.tif" in err[0] and needle in err[0]


def test_sync_joins_frames_with_force_record_and_labels_states() -> None:
    frames = analyse_stack(FOLDING, radius=8.5e-6)
    ft = frames["t_s"].to_numpy()
    t = np.linspace(0, 8, 801)
    x = np.where(t < 1.25, 0.0, (t - 1.25) * 1e-6)          # stage starts moving at 1.25 s
    F = 1e-9 * np.minimum(t, 6.0)
    table = sync_frames(ft, t, x, F, frames)
    assert list(table.columns[:7]) == ["frame", "t_s", "x_m", "F_L_N", "depth_m",
                                       "fold_detected", "fold_size_m"]
    np.testing.assert_allclose(table["F_L_N"], 1e-9 * np.minimum(ft, 6.0), rtol=1e-9)
    lab = label_states(table)
    states = dict(zip(lab["state"], lab["frame"], strict=False))
    assert states[1] == 2                                    # last frame at rest
    # first frame with a detected fold: frame 6 holds a 1.0 µm fold whose tapered tip
    # (a cusp) leaves too faint a line at SNR 8; frame 7 (2.0 µm) is found
    assert states[2] == 7
    assert states[3] == 12 and states[4] == 13 and states[5] == 14
    late = sync_frames(ft + 100, t, x, F)
    assert late["F_L_N"].isna().all()


def test_cli_track_smooth_folds_equals_apply_track(tmp_path: Path) -> None:
    """``--track smooth+folds`` is the stack-level track with fold-size tracking."""
    from afmconfocal.confocal.pipeline import apply_track

    out = tmp_path / "out"
    rc = main(["confocal", str(FOLDING), "--radius", "8.5e-6", "--mode", "precise",
               "--track", "smooth+folds", "--out", str(out), "--quiet", "--no-overlay"])
    assert rc == 0
    assert json.loads((out / "summary.json").read_text())["track"] == "smooth+folds"
    df = pd.read_csv(out / "frames.csv", keep_default_na=False)
    raw = analyse_stack(FOLDING, radius=8.5e-6, mode="precise", track="none")
    ref = apply_track(raw, 8.5e-6, track_folds=True)
    np.testing.assert_allclose(df["fold_size_m"].to_numpy(float),
                               ref["fold_size_m"].to_numpy(float), rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(df["center_x_m"].to_numpy(float),
                               ref["center_x_m"].to_numpy(float), rtol=1e-5)
