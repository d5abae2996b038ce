"""Lateral calibration by the assumed-friction-coefficient method."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from afmconfocal.io.jpk import write_jpk_force
from afmconfocal.lateral.calibration import (
    CalibrationWarning,
    calibrate_from_csv,
    calibrate_from_files,
    fit_lateral_calibration,
    load_calibration,
    loop_halfwidth,
)
from afmconfocal.synth.lateral_files import calibration_curve


@pytest.fixture(scope="module")
def cal_file(tmp_path_factory):
    rng = np.random.default_rng(3)
    curve, truth = calibration_curve(rng, alpha_N_per_V=3.1e-6, adhesion_N=8e-9,
                                     noise_V=5e-4)
    path = write_jpk_force(tmp_path_factory.mktemp("cal") / "loops.jpk-force", curve)
    return path, truth


def test_alpha_from_jpk_loops(cal_file, tmp_path):
    path, truth = cal_file
    cal = calibrate_from_files([path])
    assert cal.alpha_N_per_V == pytest.approx(truth["alpha_N_per_V"], rel=0.02)
    lo, hi = cal.alpha_ci95_N_per_V
    assert lo < truth["alpha_N_per_V"] < hi
    assert cal.adhesion_N == pytest.approx(truth["adhesion_N"], rel=0.1)
    assert cal.mu_ref == 0.4 and cal.warnings == ()
    # alpha scales with the assumed mu
    cal2 = calibrate_from_files([path], mu=0.2)
    assert cal2.alpha_N_per_V == pytest.approx(cal.alpha_N_per_V / 2, rel=1e-12)
    back = load_calibration(cal.save(tmp_path / "cal.json"))
    assert back == cal
    assert json.loads((tmp_path / "cal.json").read_text())["alpha_N_per_V"] == cal.alpha_N_per_V


def test_load_from_deflection_agrees(cal_file):
    path, truth = cal_file
    cal = calibrate_from_files([path], load_from="deflection")
    assert cal.alpha_N_per_V == pytest.approx(truth["alpha_N_per_V"], rel=0.02)


def test_halfwidth_of_an_ideal_loop():
    x = np.linspace(0, 1, 101)
    trace = 0.3 + 0.05 * np.ones_like(x) + 0.01 * x   # slope: topography, cancels
    retrace = (0.3 - 0.05 + 0.01 * x)[::-1]           # recorded backwards in time
    assert loop_halfwidth(trace, retrace) == pytest.approx(0.05, rel=1e-12)


def test_nonlinear_relation_warns():
    L = np.linspace(10e-9, 200e-9, 8)
    W = 0.4 / 2e-6 * (L + 5e-9) + 4e12 * L**2 * 1e-0
    with pytest.warns(CalibrationWarning, match="not linear"):
        cal = fit_lateral_calibration(L, W)
    assert any("not linear" in w for w in cal.warnings)


def test_exact_line_gives_exact_alpha():
    L = np.array([10e-9, 40e-9, 80e-9, 160e-9])
    W = 0.4 / 2.5e-6 * (L + 3e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cal = fit_lateral_calibration(L, W)
    assert cal.alpha_N_per_V == pytest.approx(2.5e-6, rel=1e-10)
    assert cal.adhesion_N == pytest.approx(3e-9, rel=1e-8)


def test_too_few_loads_and_bad_slope():
    with pytest.raises(ValueError, match=">= 3 different loads"):
        fit_lateral_calibration([1e-9, 2e-9], [0.1, 0.2])
    with pytest.raises(ValueError, match="does not grow"):
        fit_lateral_calibration([1e-9, 2e-9, 3e-9], [0.3, 0.2, 0.1])


def test_csv_layouts(tmp_path):
    alpha, mu = 2e-6, 0.4
    rows = ["load_N,trace_V,retrace_V"]
    for L in (20e-9, 60e-9, 120e-9, 200e-9):
        w = mu * L / alpha
        rows += [f"{L!r},{0.1 + w},{0.1 - w}" for _ in range(20)]
    p = tmp_path / "loops.csv"
    p.write_text("\n".join(rows) + "\n")
    assert calibrate_from_csv(p).alpha_N_per_V == pytest.approx(alpha, rel=1e-9)
    q = tmp_path / "widths.csv"
    q.write_text("# friction loops on glass\nload_N,halfwidth_V\n1e-8,0.002\n5e-8,0.01\n"
                 "1e-7,0.02\n")
    assert calibrate_from_csv(q).alpha_N_per_V == pytest.approx(0.4 / 2e5, rel=1e-9)
    bad = tmp_path / "bad.csv"
    bad.write_text("load_N,halfwidth_V\n1e-8,0.002\n5e-8,oops\n1e-7,0.02\n")
    with pytest.raises(ValueError, match=r"bad.csv: row 3: column 'halfwidth_V'"):
        calibrate_from_csv(bad)
    with pytest.raises(ValueError, match="no 'load_N' column"):
        (tmp_path / "x.csv").write_text("a,b\n1,2\n")
        calibrate_from_csv(tmp_path / "x.csv")
