"""The interface fit on the analytic stand-in for fem: convergence to the truth, its
confidence region, bounds where the data identify only one side, no scene evaluated
twice, and a killed fit resumed from the store."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from afmconfocal.fit import FitConfig, fit_measurements, load_measurements
from afmconfocal.fit.standin import LOG, standin_measurements, standin_outcome

REPO = Path(__file__).resolve().parents[2]
CFG = FitConfig(simulator="standin", budget=40)


def log_lines(store: Path) -> list[str]:
    p = store / LOG
    return p.read_text().split() if p.is_file() else []


# interfaces not used while the search was developed (that used 6.3 kPa, 1.3 um)
@pytest.mark.parametrize("sigma, delta", [(4.1e3, 2.7e-6), (9.5e3, 0.8e-6), (2.2e3, 1.9e-6)])
def test_fit_recovers_the_interface_within_the_budget(tmp_path, sigma, delta):
    meas = standin_measurements(sigma, delta, (0.4, 0.25), seed=3)
    res = fit_measurements(meas, tmp_path / "store", CFG)
    W = sigma * delta / 2
    assert res.simulations <= 40
    assert abs(res.best.sigma_max_Pa / sigma - 1) < 0.10
    assert abs(res.best.W_ad_J_m2 / W - 1) < 0.15
    assert res.contains(sigma, delta)
    lo, hi = res.intervals["sigma_max_Pa"]
    assert lo <= sigma <= hi
    assert res.identified["sigma_max"] == "point"
    assert res.identified["W_ad"] == "point"
    # the search converged onto the minimum: the region is small against the search range
    assert hi / lo < 1.5


def test_each_scene_is_evaluated_once_and_a_rerun_simulates_nothing(tmp_path):
    meas = standin_measurements(5.0e3, 1.6e-6, seed=1)
    store = tmp_path / "store"
    first = fit_measurements(meas, store, CFG)
    logged = log_lines(store)
    hashes = [h for e in first.evaluations for h in e.hashes]
    assert len(logged) == len(set(logged)) == first.simulated == len(hashes) == 40
    assert set(logged) == set(hashes)
    again = fit_measurements(meas, store, CFG)
    assert log_lines(store) == logged  # nothing evaluated again
    assert again.simulated == 0 and again.reused == 40
    assert [(e.sigma_max_Pa, e.delta_f_m) for e in again.evaluations] == [
        (e.sigma_max_Pa, e.delta_f_m) for e in first.evaluations]


def test_interrupted_fit_resumes_to_the_uninterrupted_result(tmp_path):
    meas = standin_measurements(7.2e3, 1.1e-6, seed=2)
    whole = fit_measurements(meas, tmp_path / "whole", CFG)

    class Stop(Exception):
        pass

    def stop_after_three(log):
        if len(log.evaluations) >= 10:
            raise Stop

    store = tmp_path / "store"
    with pytest.raises(Stop):
        fit_measurements(meas, store, CFG, on_step=stop_after_three)
    done = log_lines(store)
    assert 0 < len(done) < 40
    res = fit_measurements(meas, store, CFG)
    logged = log_lines(store)
    assert len(logged) == len(set(logged)) == 40
    assert res.simulated == 40 - len(done)
    assert [(e.sigma_max_Pa, e.delta_f_m, e.misfit) for e in res.evaluations] == [
        (e.sigma_max_Pa, e.delta_f_m, e.misfit) for e in whole.evaluations]
    assert res.best.sigma_max_Pa == whole.best.sigma_max_Pa
    assert res.intervals == whole.intervals


_CHILD = """
import sys
from afmconfocal.fit import FitConfig, fit_measurements, load_measurements
fit_measurements(load_measurements(sys.argv[1]), sys.argv[2],
                 FitConfig(simulator="standin", budget=40))
"""


def test_killed_fit_resumes_from_the_store(tmp_path):
    """SIGKILL a fit in a subprocess part way; the resumed fit simulates only what is
    missing and ends where an uninterrupted fit ends."""
    meas = standin_measurements(3.3e3, 3.1e-6, seed=4)
    meas.save(tmp_path / "measurements.json")
    whole = fit_measurements(meas, tmp_path / "whole", CFG)
    store = tmp_path / "store"
    env = {**os.environ, "PYTHONPATH": str(REPO), "AFMCONFOCAL_STANDIN_DELAY_S": "0.15"}
    p = subprocess.Popen([sys.executable, "-c", _CHILD, str(tmp_path / "measurements.json"),
                          str(store)], env=env)
    t0 = time.time()
    try:
        while len(log_lines(store)) < 16 and time.time() - t0 < 120:
            assert p.poll() is None, "the fit ended before it was killed"
            time.sleep(0.05)
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
    done = log_lines(store)
    assert 16 <= len(done) < 40
    res = fit_measurements(load_measurements(tmp_path / "measurements.json"), store, CFG)
    logged = log_lines(store)
    assert len(logged) == len(set(logged)), "a scene was evaluated twice"
    assert res.simulated == 40 - len(done)
    assert [(e.sigma_max_Pa, e.delta_f_m) for e in res.evaluations] == [
        (e.sigma_max_Pa, e.delta_f_m) for e in whole.evaluations]
    assert res.best.misfit == pytest.approx(whole.best.misfit, rel=1e-12)


def test_no_fold_bounds_sigma_max_from_above_only(tmp_path):
    """Only the fold outcome (no fold at the peak in either test) and no pull-off: σ_max is
    reported as an upper bound, δ_f as not identified."""
    meas = standin_measurements(2.0e3, 2.0e-6, seed=5, pull_off=None)
    assert not any(m.fold for m in meas.lateral)
    cfg = FitConfig(simulator="standin", budget=40,
                    weights={"curve": 0, "peak": 0, "x_peak": 0, "fold": 1, "W_ad": 0})
    res = fit_measurements(meas, tmp_path / "store", cfg)
    assert res.identified["sigma_max"] == "upper bound"
    assert res.identified["delta_f"] != "point"
    lo, hi = res.intervals["sigma_max_Pa"]
    assert lo == pytest.approx(cfg.sigma_max[0])
    # both tests fold beyond σ_c(d/R = 0.25) = 5 kPa (0.4/0.25)^0.5 (2 µm/δ_f)^0.2, at most
    # 8.4 kPa over the δ_f range (one missed fold, penalty 4, is inside the 95 % region);
    # the surrogate of the fold outcome (a step) blurs the edge by about the spacing of
    # the evaluated interfaces, so the bound is looser than that, but a bound
    assert 4e3 < hi < 12e3
    assert res.contains(2.0e3, 2.0e-6)
    text = " ".join(res.statements)
    assert "σ_max bounded from above only" in text
    assert "no fold at the peak" in text
    d = res.to_dict()
    assert d["identified"]["sigma_max"] == "upper bound"


def test_pull_off_alone_gives_a_ridge_of_equal_W_ad(tmp_path):
    meas = standin_measurements(4.0e3, 2.0e-6, seed=6, stack=False)
    cfg = FitConfig(simulator="standin", budget=30,
                    weights={"curve": 0, "peak": 0, "x_peak": 0, "fold": 0, "W_ad": 1})
    res = fit_measurements(meas, tmp_path / "store", cfg)
    W = 4.0e3 * 2.0e-6 / 2
    lo, hi = res.intervals["W_ad_J_m2"]
    assert lo < W < hi and hi / lo < 1.3
    assert res.identified["sigma_max"] != "point" or res.intervals["sigma_max_Pa"][1] / \
        res.intervals["sigma_max_Pa"][0] > 2
    assert any("ridge of equal W_ad" in s for s in res.statements)


def test_pull_off_not_reached_is_a_lower_bound(tmp_path):
    """W_ad from a pull-off not reached only bounds from below: interfaces above it are
    not penalised, below they are."""
    from afmconfocal.fit.objective import interface_terms

    meas = standin_measurements(4.0e3, 2.0e-6, pull_off=False)
    W_lb = meas.pull_off.W_ad_J_m2
    assert interface_terms(meas, 4e3, 2e-6, CFG)["W_ad"] == 0.0  # W = 2 W_lb
    below = float(interface_terms(meas, 0.5 * W_lb * 2 / 2e-6, 2e-6, CFG)["W_ad"])
    assert below == pytest.approx((0.5 / CFG.W_ad_error) ** 2)


def test_misfit_terms_at_known_residuals():
    from afmconfocal.fit.objective import SimOutcome, misfit

    meas = standin_measurements(4.0e3, 2.0e-6, noise_N=1e-9, seed=0)
    outs = []
    for m in meas.lateral:
        o = standin_outcome(4.0e3, 2.0e-6, m.d_over_R)
        outs.append(SimOutcome(o["x_m"], o["F_lateral_N"], o["F_peak_N"] * 1.1,
                               o["x_peak_m"], bool(o["fold_before_peak"]), 0.0))
    J, terms, _ = misfit(meas, outs, 4.0e3, 2.0e-6, CFG)
    # F_peak 10 % high against σ_P = sqrt(noise² + (6 % F_peak)²) in each test (fast level)
    want = sum((0.1 * m.F_peak_N) ** 2 / (m.noise_N ** 2 + (0.06 * m.F_peak_N) ** 2)
               for m in meas.lateral)
    assert terms["peak"] == pytest.approx(want, rel=1e-9)
    assert terms["x_peak"] == pytest.approx(0.0, abs=1e-20)
    assert terms["W_ad"] == pytest.approx(0.0, abs=1e-20)
    assert terms["curve"] < 0.1  # the same curve, with 1 nN noise
    flipped = [SimOutcome(o.x_m, o.force_N, o.F_peak_N, o.x_peak_m, not o.fold, 1e-6)
               for o in outs]
    _, t2, _ = misfit(meas, flipped, 4.0e3, 2.0e-6, CFG)
    assert t2["fold"] == pytest.approx(2 * CFG.fold_penalty)
    failed = [SimOutcome(np.zeros(0), np.zeros(0), np.nan, np.nan, False, np.nan, ok=False),
              outs[1]]
    assert np.isnan(misfit(meas, failed, 4.0e3, 2.0e-6, CFG)[0])


def test_measurements_round_trip(tmp_path):
    meas = standin_measurements(6.0e3, 1.0e-6)
    back = load_measurements(meas.save(tmp_path / "m.json"))
    assert back == meas
    (tmp_path / "bad.json").write_text('{"schema": "other"}')
    with pytest.raises(ValueError, match="bad.json: not afmconfocal.fit-measurements/1"):
        load_measurements(tmp_path / "bad.json")


def test_failed_simulations_are_the_worst_points_and_the_fit_goes_on(tmp_path, monkeypatch):
    """Scenes whose simulation fails (here: every σ_max above 12 kPa) get a NaN misfit, are
    left out of the surrogate, and the fit still finds the interface."""
    import afmconfocal.fit.simulator as simulator
    from afmconfocal.fit.objective import SimOutcome

    real = simulator.outcome

    def failing(store, scene):
        if scene["interface"]["sigma_max"] > 12e3:
            nan = float("nan")
            return SimOutcome(np.zeros(0), np.zeros(0), nan, nan, False, nan, ok=False)
        return real(store, scene)

    monkeypatch.setattr("afmconfocal.fit.search.outcome", failing)
    meas = standin_measurements(5.0e3, 1.5e-6, seed=8)
    res = fit_measurements(meas, tmp_path / "store", CFG)
    bad = [e for e in res.evaluations if e.sigma_max_Pa > 12e3]
    assert bad and all(np.isnan(e.misfit) for e in bad)
    assert abs(res.best.sigma_max_Pa / 5.0e3 - 1) < 0.1
    assert res.to_dict()["evaluations"][bad[0].index]["misfit"] is None


def test_region_widens_when_the_residuals_exceed_their_uncertainties(tmp_path):
    """One test's F_peak 25 % off the model (a model error the stated 3 % does not cover):
    the least misfit exceeds its degrees of freedom and the region is widened by the ratio."""
    from dataclasses import replace

    from afmconfocal.fit.result import dof

    meas = standin_measurements(4.0e3, 2.0e-6, seed=9)
    bad = replace(meas.lateral[0], F_peak_N=1.25 * meas.lateral[0].F_peak_N)
    meas = replace(meas, lateral=(bad, meas.lateral[1]))
    res = fit_measurements(meas, tmp_path / "store", CFG)
    assert dof(meas, CFG) == 2 * 4 + 1 - 2
    assert res.best.misfit > res.dof
    assert res.scale == pytest.approx(res.best.misfit / res.dof)
    assert res.delta_misfit == pytest.approx(5.991464547 * res.scale, rel=1e-6)
    assert any("region is widened" in s for s in res.statements)
    plain = fit_measurements(meas, tmp_path / "store", replace(CFG, scale_region=False))
    assert plain.scale == 1.0
    lo, hi = res.intervals["sigma_max_Pa"]
    plo, phi = plain.intervals["sigma_max_Pa"]
    assert lo <= plo and hi >= phi and (hi / lo) > (phi / plo)
