"""Acceptance of the fit on the synthetic 60:1 Sylgard sweep (2 % noise) against its truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from afmconfocal.rheology import SYLGARD60, PronyFitError, fit_prony, read_rheology
from afmconfocal.rheology.diagnostics import band

# RMS relative residual of the generating series against the noisy data (shared README)
FLOOR_STORAGE, FLOOR_LOSS = 0.0166, 0.0193


def test_noise_floor_of_the_data(sylgard_csv):
    d = read_rheology(sylgard_csv)
    rs = np.sqrt(np.mean((SYLGARD60.storage(d.omega_rad_s) / d.G_storage_Pa - 1) ** 2))
    rl = np.sqrt(np.mean((SYLGARD60.loss(d.omega_rad_s) / d.G_loss_Pa - 1) ** 2))
    assert rs == pytest.approx(FLOOR_STORAGE, abs=2e-4)
    assert rl == pytest.approx(FLOOR_LOSS, abs=2e-4)


def test_reaches_noise_floor(sylgard_fit):
    f = sylgard_fit
    # reaches the floor (not above it by more than 10 %) ...
    assert f.rms_rel["storage"] <= 1.10 * FLOOR_STORAGE
    assert f.rms_rel["loss"] <= 1.10 * FLOOR_LOSS
    # ... and does not chase the noise far below it (13 parameters on 60 values)
    assert f.rms_rel["storage"] >= 0.90 * FLOOR_STORAGE
    assert f.rms_rel["loss"] >= 0.65 * FLOOR_LOSS


def test_selects_true_number_of_modes_and_G_inf(sylgard_fit):
    f = sylgard_fit
    assert f.n_modes == 6
    assert f.series.G_inf_Pa == pytest.approx(1890.0, rel=0.03)
    assert np.all(f.series.G_Pa > 0)
    ratios = f.series.tau_s[1:] / f.series.tau_s[:-1]
    assert np.all(ratios >= 1.25)


def test_relaxation_modulus_matches_generating_series(sylgard_fit):
    t = np.logspace(-2, 2, 81)
    err = sylgard_fit.series.relaxation(t) / SYLGARD60.relaxation(t) - 1
    assert np.sqrt(np.mean(err**2)) < 0.01
    assert np.abs(err).max() < 0.015


def test_bands_cover_truth(sylgard_fit):
    f = sylgard_fit
    t = np.logspace(-2, 2, 41)
    _, lo, hi = band(f.series, f.cov_log, "relaxation", t)
    truth = SYLGARD60.relaxation(t)
    assert np.mean((truth >= lo) & (truth <= hi)) >= 0.75  # measured 81 % for the 95 % band
    w = np.logspace(-2, 2, 41)
    for q in ("storage", "loss"):
        v, lo, hi = band(f.series, f.cov_log, q, w)
        assert np.all(lo <= v) and np.all(v <= hi)
        assert np.median((hi - lo) / v) < 0.05  # in-window bands are tight


def test_G0_extrapolation_is_warned(sylgard_fit):
    assert any(w.startswith("G0 =") and "extrapolation" in w for w in sylgard_fit.warnings)
    assert 30e3 < sylgard_fit.series.G0_Pa < 60e3  # true 38.19 kPa, an extrapolation


def test_fixed_modes_and_aic_and_noise_criteria(sylgard_csv):
    d = read_rheology(sylgard_csv)
    f4 = fit_prony(d, modes=4)
    assert f4.n_modes <= 4 and f4.criterion == "fixed"
    fa = fit_prony(d, criterion="aic")
    assert fa.n_modes == 6
    fn = fit_prony(d, criterion="noise", noise_rel=0.02)
    assert fn.n_modes in (5, 6) and max(fn.rms_rel.values()) <= 0.022
    with pytest.raises(PronyFitError):
        fit_prony(d, criterion="noise")


def test_sigma_weights(sylgard_csv, tmp_path):
    d = read_rheology(sylgard_csv)
    rows = ["omega_rad_s,Gp_Pa,Gpp_Pa,sigma_Gp_Pa,sigma_Gpp_Pa"]
    for w, a, b in zip(d.omega_rad_s, d.G_storage_Pa, d.G_loss_Pa, strict=True):
        rows.append(f"{w:.17g},{a:.17g},{b:.17g},{0.02 * a:.17g},{0.02 * b:.17g}")
    p = tmp_path / "sig.csv"
    p.write_text("\n".join(rows) + "\n")
    ds = read_rheology(p)
    assert ds.sigma_storage_Pa is not None
    f = fit_prony(ds, weights="sigma")
    assert f.series.G_inf_Pa == pytest.approx(1890.0, rel=0.03)
    with pytest.raises(PronyFitError, match="σ"):
        fit_prony(d, weights="sigma")


def test_relaxation_domain_fit():
    from afmconfocal.rheology import RelaxationData

    t = np.logspace(-2.5, 2.5, 40)
    rng = np.random.default_rng(1)
    g = SYLGARD60.relaxation(t) * (1 + 0.005 * rng.standard_normal(t.size))
    f = fit_prony(RelaxationData(t, g, source="synthetic G(t)"))
    tt = np.logspace(-2, 2, 41)
    err = f.series.relaxation(tt) / SYLGARD60.relaxation(tt) - 1
    assert np.abs(err).max() < 0.01
    assert f.series.G_inf_Pa == pytest.approx(1890.0, rel=0.05)
    assert "relaxation" in f.rms_rel


def test_sample_data_fit():
    path = Path(__file__).resolve().parents[2] / "sample_data" / "rheology_sylgard60.tsv"
    if not path.is_file():
        pytest.skip("sample_data/rheology_sylgard60.tsv not generated")
    f = fit_prony(read_rheology(path))
    t = np.logspace(-2, 2, 41)
    err = f.series.relaxation(t) / SYLGARD60.relaxation(t) - 1
    assert np.sqrt(np.mean(err**2)) < 0.03
    assert max(f.rms_rel.values()) < 0.025
