"""Lateral tests on the synthetic files (fold and no-fold signatures) and hard cases."""

from __future__ import annotations

import json

import numpy as np
import pytest

import afmconfocal
from afmconfocal.lateral.analysis import analyse_lateral, analyse_lateral_arrays
from afmconfocal.synth.lateral_files import generate_set, lateral_force_model


@pytest.fixture(scope="module")
def lateral_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("lateral")
    generate_set(out, seed=11)
    return sorted(out.glob("lateral_*.jpk-force"))


def _truth(path):
    return json.loads(path.with_name(path.name + ".truth.json").read_text())


def test_peak_and_signatures(lateral_set):
    assert len(lateral_set) == 24  # 4 d/R x 3 v x fold/no fold
    for path in lateral_set:
        t = _truth(path)
        r = analyse_lateral(afmconfocal.load(path)[0], alpha_N_per_V=t["alpha_N_per_V"])
        assert r.F_peak_N == pytest.approx(t["F_peak_N"], rel=0.01), path.name
        assert r.x_peak_m == pytest.approx(t["x_peak_m"], rel=0.1), path.name
        assert r.speed_m_per_s == pytest.approx(t["v_m_per_s"], rel=1e-3)
        assert ("x_from_speed" in r.flags) == (not t["stage_channel"])
        assert r.depth_m / t["radius_m"] == pytest.approx(t["d_over_R"], rel=0.05), path.name
        # median of the last 40 dwell points: about 1.25 sigma / sqrt(40)
        noise_V = t["noise_N"] / t["alpha_N_per_V"]
        assert r.baseline_V == pytest.approx(t["baseline_V"], abs=4 * 1.25 * noise_V / 40**0.5)
        assert r.stiffness_N_per_m > 0
        if t["folding"]:
            # every fold release is a precipitous drop, at the true place
            assert len(r.precipitous_drops) == len(t["drops_x_m"]), path.name
            for d, x in zip(r.precipitous_drops, t["drops_x_m"], strict=True):
                assert d.x_start_m <= x + 0.1e-6 and d.x_end_m >= x - 0.1e-6
            # one-sided local means: the cusp after the release reads a little high
            assert r.precipitous_drops[0].size_N == pytest.approx(t["first_drop_N"], rel=0.15)
        else:
            assert r.precipitous_drops == ()
            assert r.plateau_N == pytest.approx(t["plateau_N"], rel=0.02), path.name
            assert r.stick_slip_events > 0
            assert r.stick_slip_mean_N < 0.05 * t["F_peak_N"]


def test_test_that_ends_before_the_peak():
    rng = np.random.default_rng(0)
    x = np.linspace(0, 3e-6, 600)  # stops at 0.8 x_peak
    f, _ = lateral_force_model(x, F_peak_N=50e-9, x_peak_m=3.75e-6, folding=False, rng=rng)
    r = analyse_lateral_arrays(x, f + 2e-10 * rng.standard_normal(x.size))
    assert "ends_before_peak" in r.flags
    assert np.isnan(r.plateau_N) and r.stick_slip_events == 0


def test_nans_in_the_lateral_channel():
    rng = np.random.default_rng(1)
    x = np.linspace(0, 20e-6, 1500)
    f, feats = lateral_force_model(x, F_peak_N=50e-9, x_peak_m=4e-6, folding=True, rng=rng)
    f = f + 2.5e-10 * rng.standard_normal(x.size)
    f[::37] = np.nan
    r = analyse_lateral_arrays(x, f)
    assert "nan_removed" in r.flags
    assert r.F_peak_N == pytest.approx(50e-9, rel=0.01)
    with pytest.raises(ValueError, match="finite points"):
        analyse_lateral_arrays(x[:20], np.full(20, np.nan))


def test_flat_noise_only_record():
    rng = np.random.default_rng(2)
    x = np.linspace(0, 10e-6, 800)
    r = analyse_lateral_arrays(x, 1e-11 * rng.standard_normal(x.size))
    assert abs(r.F_peak_N) < 1e-10
    assert r.precipitous_drops == ()


def test_a_record_that_ends_in_the_fall_after_the_peak_has_its_peak():
    """A slide stopped just after a sudden fall (a fold collapsing; a simulation stopped 25 %
    below its peak) shows its peak although the maximum lies in the last 2 % of the record;
    a record still at its maximum at the end does not."""
    rng = np.random.default_rng(1)
    x = np.linspace(0, 10e-6, 5000)
    f = 100e-9 * np.minimum(x / 9.95e-6, 1.0) ** 0.5
    f[x > 9.97e-6] *= 0.7  # the fall, 0.03 um before the end (15 points)
    r = analyse_lateral_arrays(x, f + 2e-10 * rng.standard_normal(x.size))
    assert "ends_before_peak" not in r.flags
    assert r.F_peak_N == pytest.approx(100e-9, rel=0.01)
    assert r.x_peak_m == pytest.approx(9.96e-6, abs=0.05e-6)
    g = 100e-9 * np.minimum(x / 9.95e-6, 1.0) ** 0.5  # no fall: the peak is not shown
    g[x > 9.97e-6] *= 0.95
    assert "ends_before_peak" in analyse_lateral_arrays(
        x, g + 2e-10 * rng.standard_normal(x.size)).flags
