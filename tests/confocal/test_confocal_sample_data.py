"""The committed sample stacks: regenerated as the same data, and analysed against their truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from golden import assert_same_file

from afmconfocal.confocal import analyse_stack
from afmconfocal.synth import generator

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_data"
NAMES = ("confocal_folding.tif", "confocal_nonfolding.tif")


def test_regenerating_gives_the_same_data(tmp_path: Path) -> None:
    written = generator("confocal")(tmp_path, 0)
    assert sorted(p.name for p in written) == sorted(
        [n for n in NAMES] + [n + ".truth.json" for n in NAMES])
    for p in written:
        assert_same_file(p, SAMPLE / p.name)  # as data: floats differ in the last digit by CPU
        assert p.stat().st_size < 2_000_000


@pytest.fixture(scope="module")
def folding():
    truth = json.loads((SAMPLE / "confocal_folding.tif.truth.json").read_text())
    return analyse_stack(SAMPLE / "confocal_folding.tif", radius=8.5e-6), truth


def test_folding_stack_sphere_depth_and_folds(folding) -> None:
    df, truth = folding
    assert list(df.columns[:10]) == ["frame", "t_s", "center_x_m", "center_z_m", "radius_m",
                                     "depth_m", "d_over_R", "fold_detected", "fold_size_m",
                                     "flags"]
    tf = truth["frames"]
    cx = df.center_x_m.to_numpy() - [t["center_x_m"] for t in tf]
    cz = df.center_z_m.to_numpy() - [t["center_z_m"] for t in tf]
    dd = df.depth_m.to_numpy() - [t["depth_m"] for t in tf]
    assert np.median(np.abs(cx)) < 0.05e-6 and np.max(np.abs(cx)) < 0.1e-6
    assert np.median(np.abs(cz)) < 0.05e-6 and np.max(np.abs(cz)) < 0.08e-6
    assert np.max(np.abs(dd)) < 0.06e-6
    np.testing.assert_allclose(df.d_over_R, 0.4, atol=0.01)
    np.testing.assert_allclose(df.t_s, 0.5 * np.arange(16))
    L = np.array([t["fold"]["length_m"] if t["fold"] else 0.0 for t in tf])
    det = df.fold_detected.to_numpy()
    # every fold of 2 µm and more is found, none where there is none; the 1.0 µm fold
    # of frame 6 (its tip a cusp: tapered to zero width) is too faint at SNR 8
    assert det[L >= 1.5e-6].all() and not det[L == 0].any()
    assert det[L >= 1e-6].sum() == (L >= 1e-6).sum() - 1 and not det[6]
    # sizes of the detected folds against the centre-line length: 5 of 6 within 0.3 µm
    # (0.005-0.17 µm), the growing 2 µm fold of frame 7 0.31 µm long
    hit = det & (L > 0)
    err = np.abs(df.fold_size_m.to_numpy()[hit] - L[hit])
    assert hit.sum() == 6 and np.sum(err < 0.3e-6) >= 5 and np.max(err) < 0.35e-6
    assert (df["flags"] == "").all()


def test_nonfolding_stack_has_no_fold() -> None:
    df = analyse_stack(SAMPLE / "confocal_nonfolding.tif", radius=8.5e-6)
    assert not df.fold_detected.any()
    assert (df.fold_size_m == 0).all()
    np.testing.assert_allclose(df.depth_m, 3.4e-6, atol=0.06e-6)


def test_trailing_contact_line_rises_while_dragged(folding) -> None:
    df, truth = folding
    tf = truth["frames"]
    # the trailing contact widens (adhesion): its height above the far field rises
    assert df.contact_trail_height_m.iloc[14] > df.contact_trail_height_m.iloc[0] + 0.2e-6
    lead = df.contact_lead_height_m.to_numpy()[[0, 1, 2, 14, 15]]
    true_lead = np.array([tf[i]["contact_lead_height_m"] for i in (0, 1, 2, 14, 15)])
    assert np.max(np.abs(lead - true_lead)) < 0.4e-6


def test_fold_size_before_it_is_pulled_under(folding) -> None:
    from afmconfocal.confocal.pipeline import fold_size_before_pull_under

    df, truth = folding
    # truth: the fold grows to 3 µm at the leading edge (frame 8), then travels under
    size = fold_size_before_pull_under(df)
    assert abs(size - 3.0e-6) < 0.1e-6                 # 2.95 µm
    assert df["fold_under_probe"].iloc[10:13].all() and not df["fold_under_probe"].iloc[6:9].any()
