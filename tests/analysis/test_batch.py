"""``afmconfocal batch`` on a generated lab folder."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from afmconfocal.cli import main
from afmconfocal.synth.lateral_files import generate
from afmconfocal.workflow.batch import COLUMNS, run_batch


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    root = tmp_path_factory.mktemp("lab")
    generate(root / "day1", seed=5)
    (root / "day1" / "probe.json").write_text(json.dumps({"radius_m": 8.5e-6}))
    return root


def test_batch_table(lab, tmp_path):
    s = run_batch(lab, tmp_path / "out", jobs=1, progress=False)
    table = pd.read_csv(tmp_path / "out" / "curves.csv")
    assert list(table.columns) == COLUMNS
    assert s.failed == [] and s.kinds == {"calibration": 1, "lateral": 8}
    cal = json.loads((tmp_path / "out" / "calibration.json").read_text())
    truth_alpha = json.loads((lab / "day1" / "calibration_loops_glass.jpk-force.truth.json")
                             .read_text())["alpha_N_per_V"]
    assert cal["alpha_N_per_V"] == pytest.approx(truth_alpha, rel=0.02)
    lat = table[table.kind == "lateral"]
    for _, row in lat.iterrows():
        t = json.loads(open(row.file + ".truth.json").read())
        assert row.F_peak_N == pytest.approx(t["F_peak_N"], rel=0.01)
        assert row.d_over_R == pytest.approx(t["d_over_R"], rel=0.05)
        assert row.v_m_per_s == pytest.approx(t["v_m_per_s"], rel=1e-3)
    assert len(list((tmp_path / "out" / "plots").glob("*.png"))) == 9


def test_bad_file_goes_on_and_exit_status(lab, tmp_path, capsys):
    folder = tmp_path / "lab"
    shutil.copytree(lab, folder)
    (folder / "day1" / "truncated.jpk-force").write_bytes(
        (folder / "day1" / "calibration_loops_glass.jpk-force").read_bytes()[:5000])
    cal = tmp_path / "cal.json"
    run_batch(lab, tmp_path / "first", progress=False, plots=False)
    shutil.copy(tmp_path / "first" / "calibration.json", cal)
    rc = main(["batch", str(folder), "--out", str(tmp_path / "out"), "--calibration", str(cal),
               "--no-plots", "--quiet", "--jobs", "2"])
    assert rc == 1
    table = pd.read_csv(tmp_path / "out" / "curves.csv")
    bad = table[table.file.str.endswith("truncated.jpk-force")]
    assert len(bad) == 1 and "truncated.jpk-force" in bad.error.iloc[0]
    good = table[~table.file.str.endswith("truncated.jpk-force")]
    assert good.error.isna().all() and len(good) == 9
    assert np.isfinite(good[good.kind == "lateral"].F_peak_N).all()
    rc = main(["batch", str(lab), "--out", str(tmp_path / "out2"), "--calibration", str(cal),
               "--no-plots", "--quiet"])
    assert rc == 0
    assert "failed" in capsys.readouterr().err  # the first run listed its failure


def test_lateral_without_calibration_is_an_error_row(lab, tmp_path):
    one = next((lab / "day1").glob("lateral_fold_dR0.4_v1um_s.jpk-force"))
    s = run_batch(one, tmp_path / "out", progress=False, plots=False)
    table = pd.read_csv(tmp_path / "out" / "curves.csv")
    assert s.failed == [str(one)]
    assert "no lateral calibration" in table.error.iloc[0]


def test_batch_on_sample_data(tmp_path):
    """The README's main job: every bundled file is analysed and agrees with its truth."""
    from pathlib import Path

    sample = Path(__file__).resolve().parents[2] / "sample_data"
    s = run_batch(sample, tmp_path / "out", progress=False, plots=False)
    assert s.failed == []
    table = pd.read_csv(tmp_path / "out" / "curves.csv")
    assert set(table.kind) >= {"calibration", "lateral", "adhesion"}
    for _, row in table.iterrows():
        truth_path = Path(row.file + ".truth.json")
        if not truth_path.is_file():
            continue
        t = json.loads(truth_path.read_text())
        if row.kind == "lateral":  # fem's F_peak (the virtual lab's lateral tests)
            assert row.F_peak_N == pytest.approx(t["F_peak_N"], rel=0.01), row.file
            assert row.x_peak_m == pytest.approx(t["x_peak_m"], abs=0.3e-6), row.file
            assert row.d_over_R == pytest.approx(t["d_over_R"], abs=0.01), row.file
            assert "ends_before_peak" not in str(row.flags), row.file
        elif row.kind == "confocal" and "frames_csv" in t:  # virtual stacks: depth from
            truth = pd.read_csv(truth_path.parent / t["frames_csv"])  # the reference stack
            assert row.d_over_R == pytest.approx(truth.d_over_R.median(), abs=0.01), row.file
        elif row.kind == "adhesion" and "W_ad_J_m2" in t:  # virtual normal curves
            assert row.W_ad_J_m2 == pytest.approx(t["W_ad_J_m2"], rel=0.05), row.file
        elif row.kind == "adhesion" and "W_J_m2" in t:
            flags = row["flags"] if isinstance(row["flags"], str) else ""
            attached = "pull_off_not_reached" in flags
            assert attached == (not t["detached"]), row.file
            if not attached:
                assert row.W_ad_J_m2 == pytest.approx(t["W_J_m2"], rel=0.03), row.file
