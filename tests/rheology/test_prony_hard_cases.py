"""Hard cases: close τ, 26 decades, pure noise, one point, G'' <= 0 rows, liquids."""

from __future__ import annotations

import time

import numpy as np
import pytest

from afmconfocal.rheology import (
    SYLGARD60,
    FrequencySweep,
    PronyFitError,
    PronySeries,
    fit_prony,
    read_rheology,
)
from afmconfocal.rheology.export import abaqus_lines


def sweep(series: PronySeries, w, noise: float, seed: int = 0) -> FrequencySweep:
    rng = np.random.default_rng(seed)
    gp = series.storage(w) * (1 + noise * rng.standard_normal(w.size))
    gpp = series.loss(w) * (1 + noise * rng.standard_normal(w.size))
    return FrequencySweep(np.asarray(w, float), gp, gpp, source="synthetic")


def test_closely_spaced_relaxation_times_are_merged():
    truth = PronySeries(500.0, [5000.0, 1000.0, 1000.0], [0.01, 1.0, 1.1])
    f = fit_prony(sweep(truth, np.logspace(-3, 3, 40), 0.01))
    s = f.series
    assert np.all(s.G_Pa > 0) and s.G_inf_Pa >= 0
    assert np.all(s.tau_s[1:] / s.tau_s[:-1] >= 1.25)  # no near-duplicates survive
    assert s.n_modes <= 3
    t = np.logspace(-2.5, 2.5, 51)
    assert np.abs(s.relaxation(t) / truth.relaxation(t) - 1).max() < 0.01
    assert s.G_inf_Pa == pytest.approx(500.0, rel=0.03)


def test_26_decade_master_curve_completes_with_warning(pyvisco_master_csv):
    d = read_rheology(pyvisco_master_csv)
    t0 = time.perf_counter()
    f = fit_prony(d)
    # a guard against a runaway fit only (its speed is benchmarks/bench_prony.py's): a
    # 30 s bound failed at 32 s with four processes on the two CI cores
    assert time.perf_counter() - t0 < 120
    s = f.series
    assert np.all(s.G_Pa >= 0) and s.G_inf_Pa >= 0
    assert np.all(np.isfinite(s.G_Pa)) and s.G0_Pa < 2e10  # bounded: no ±1e9 kPa excursions
    assert any("large RMS relative residual" in w for w in f.warnings)
    # Kramers-Kronig-inconsistent low-frequency end: NNLS stays near 20 % / 13 % (reference)
    assert 0.10 < f.rms_rel["storage"] < 0.30
    assert 0.08 < f.rms_rel["loss"] < 0.30
    assert 10 <= s.n_modes <= 40


def test_pure_noise_gives_few_non_negative_modes():
    rng = np.random.default_rng(3)
    w = np.logspace(-2, 2, 30)
    d = FrequencySweep(w, 1e3 * rng.lognormal(0, 0.3, w.size), 3e2 * rng.lognormal(0, 0.3, w.size),
                       source="noise")
    f = fit_prony(d)
    assert np.all(f.series.G_Pa >= 0) and f.series.G_inf_Pa >= 0
    assert f.n_modes <= 3
    assert any("large RMS relative residual" in w for w in f.warnings)
    assert np.all(np.isfinite(f.cov_log))


def test_single_point_is_a_clear_error(tmp_path):
    p = tmp_path / "one.csv"
    p.write_text("omega_rad_s,Gp_Pa,Gpp_Pa\n1.0,2000,300\n")
    d = read_rheology(p)
    assert d.n == 1
    with pytest.raises(PronyFitError, match=r"one.csv: 1 point\(s\); a Prony fit needs at least 3"):
        fit_prony(d)


def test_nonpositive_loss_rows_are_dropped_with_warning(sylgard_csv):
    d = read_rheology(sylgard_csv)
    gpp = d.G_loss_Pa.copy()
    gpp[[0, 5, 17]] = [0.0, -20.0, 0.0]
    bad = FrequencySweep(d.omega_rad_s, d.G_storage_Pa, gpp, source=d.source)
    f = fit_prony(bad)
    assert f.dropped_rows == (0, 5, 17)
    assert any("G'' <= 0" in w and "1, 6, 18" in w for w in f.warnings)
    assert np.isnan(f.residuals["loss"][[0, 5, 17]]).all()
    assert f.series.G_inf_Pa == pytest.approx(1890.0, rel=0.03)
    t = np.logspace(-2, 2, 41)
    assert np.sqrt(np.mean((f.series.relaxation(t) / SYLGARD60.relaxation(t) - 1) ** 2)) < 0.01


def test_liquid_like_data_gives_zero_plateau():
    truth = PronySeries(0.0, [1e4, 1e3], [0.01, 1.0])
    w = np.logspace(-3, 3, 37)
    f = fit_prony(sweep(truth, w, 0.01))
    s = f.series
    assert s.G_inf_Pa < 1e-3 * truth.storage(w[0])  # ~0: no spurious plateau
    assert np.all(s.G_Pa >= 0)
    t = np.logspace(-3, 0.5, 41)  # to 3 τ of the slow mode (G(t) down to 5e-3 G0)
    assert np.abs(s.relaxation(t) / truth.relaxation(t) - 1).max() < 0.02
    assert any("liquid" in n for n in f.notes) or s.G_inf_Pa == 0
    forced = fit_prony(sweep(truth, w, 0.01), plateau=False)
    assert forced.series.G_inf_Pa == 0.0
    assert any("sum g_i >= 1" in line for line in abaqus_lines(forced.series))


def test_too_many_fixed_modes_is_an_error(sylgard_csv):
    with pytest.raises(PronyFitError, match="modes=40"):
        fit_prony(read_rheology(sylgard_csv), modes=40)


def test_invalid_arrays_are_rejected():
    w = np.logspace(-1, 1, 5)
    with pytest.raises(PronyFitError, match="finite and positive"):
        fit_prony(FrequencySweep(w, -np.ones(5), np.ones(5), source="neg"))
    with pytest.raises(PronyFitError, match="finite and positive"):
        fit_prony(FrequencySweep(w, np.full(5, np.nan), np.ones(5), source="nan"))
