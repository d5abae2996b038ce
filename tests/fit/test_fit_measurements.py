"""The fit's measurements from the batch of virtual-lab files (a committed fem result), and
the fold outcome at the peak from a stack's frame table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from afmconfocal.fit.measurement import fold_at_peak, pair_key, peak_passed

FOLD = Path(__file__).resolve().parents[1] / "data" / "virtual_fold"


def test_measurements_from_the_batch_of_virtual_lab_files(tmp_path):
    from afmconfocal.fit import FitConfig
    from afmconfocal.fit.run import measurements_from_folder
    from afmconfocal.virtual import write_virtual_lab
    from afmconfocal.virtual.result import load_result

    truth = load_result(FOLD)
    write_virtual_lab([FOLD], tmp_path / "lab", seed=0, instruments=("lateral", "normal"))
    meas = measurements_from_folder(tmp_path / "lab", tmp_path / "out", FitConfig())
    (m,) = meas.lateral
    s = truth.summary
    assert m.peak_reached
    assert m.F_peak_N == pytest.approx(s["F_peak_N"], rel=0.03)
    assert abs(m.x_peak_m - s["x_peak_m"]) < 0.3e-6
    assert m.d_over_R == pytest.approx(truth.scene["loading"]["depth"] / truth.radius_m,
                                       abs=0.01)
    assert m.v_m_per_s == pytest.approx(1e-6, rel=0.01)
    assert m.fold is None  # no stack recorded
    assert max(m.x_m) <= m.x_peak_m and len(m.x_m) <= 100
    assert meas.radius_m == pytest.approx(truth.radius_m)
    assert meas.pull_off is not None and meas.pull_off.reached
    assert meas.pull_off.W_ad_J_m2 == pytest.approx(truth.W_ad_J_per_m2, rel=0.05)


def frames(sizes: list[float], dt: float = 0.5) -> pd.DataFrame:
    return pd.DataFrame({"t_s": 100.0 + dt * np.arange(len(sizes)),
                         "fold_detected": [s > 0 for s in sizes], "fold_size_m": sizes})


def test_fold_at_peak_counts_frames_up_to_the_peak_travel():
    # 0.5 s frames at 1 um/s: frame k at k * 0.5 um; a fold from frame 6 (3 um) on
    table = frames([0, 0, 0, 0, 0, 0, 1e-6, 2e-6, 3e-6, 4e-6])
    assert fold_at_peak(table, 2.9e-6, 1e-6) == (False, None)
    assert fold_at_peak(table, 3.6e-6, 1e-6) == (True, 2e-6)
    assert fold_at_peak(table, 1.0e-3, 1e-6) == (True, 4e-6)
    assert fold_at_peak(None, 1e-6, 1e-6) == (None, None)


def test_pairing_and_peak_passed():
    assert pair_key("/a/run_dR0.25_lateral.jpk-force") == pair_key("/a/run_dR0.25_confocal.tif")
    assert pair_key("/a/x_lateral.jpk-force") != pair_key("/b/x_confocal.tif")
    x = np.linspace(0, 10e-6, 200)
    rise = np.minimum(x, 5e-6) * 1e-1
    assert not peak_passed(x, rise, float(rise.max()), 5e-6, 1e-9)
    drop = np.where(x < 5e-6, x, 10e-6 - x) * 1e-1
    assert peak_passed(x, drop, float(drop.max()), 5e-6, 1e-9)
