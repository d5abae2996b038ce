"""Hard cases of the normal-adhesion analysis, each its own test."""

from __future__ import annotations

import numpy as np
import pytest

import afmconfocal
from afmconfocal.adhesion import (
    AdhesionError,
    analyse_adhesion,
    analyse_adhesion_arrays,
    select_height_channel,
)
from afmconfocal.io.jpk.writer import WriterCurve, write_jpk_force
from afmconfocal.io.records import Curve, CurveMetadata, Segment, SegmentSettings
from afmconfocal.synth.adhesion_files import adhesion_curve

R = 8.5e-6


def _arrays(curve: WriterCurve):
    app = curve.segments[0].channels
    ret = curve.segments[-1].channels
    return ([np.array(app["measuredHeight"]), np.array(app["vDeflection"]),
             np.array(ret["measuredHeight"]), np.array(ret["vDeflection"])],
            curve.spring_constant)


def _run(curve: WriterCurve, **kw):
    arrays, k = _arrays(curve)
    return analyse_adhesion_arrays(*arrays, spring_constant=k, radius=R, **kw)


def test_flat_baseline():
    curve, t = adhesion_curve(np.random.default_rng(3), W=20e-3, E_star=100e3, tilt=0.0,
                              offset=0.0)
    r = _run(curve)
    assert abs(r.baseline_slope_N_m) < 1e-3
    assert r.flags == ()
    assert r.W_ad_J_m2 == pytest.approx(t["W_J_m2"], rel=0.03)
    assert r.E_star_two_point_Pa == pytest.approx(t["E_star_Pa"], rel=0.05)


def test_noisy_baseline():
    # 3 % of F_ad noise (6× the realistic level) and a steep tilt: no false flags,
    # W_ad within 5 %, E* within 15 %
    curve, t = adhesion_curve(np.random.default_rng(4), W=20e-3, E_star=100e3, noise=0.03,
                              tilt=0.02)
    r = _run(curve)
    assert r.flags == ()
    assert r.baseline_slope_N_m == pytest.approx(0.02, rel=0.3)  # σ_slope ≈ 8 % here
    assert r.W_ad_J_m2 == pytest.approx(t["W_J_m2"], rel=0.05)
    assert r.E_star_two_point_Pa == pytest.approx(t["E_star_Pa"], rel=0.15)
    assert r.E_star_fit_Pa == pytest.approx(t["E_star_Pa"], rel=0.15)


def test_no_contact():
    rng = np.random.default_rng(5)
    h_app = np.linspace(30e-6, 25e-6, 1000)
    h_ret = h_app[::-1].copy()
    base = 1e-9 + 0.002 * (h_app - 25e-6)
    f_app = base + 1e-10 * rng.standard_normal(1000)
    f_ret = base[::-1] + 1e-10 * rng.standard_normal(1000)
    r = analyse_adhesion_arrays(h_app, f_app, h_ret, f_ret, spring_constant=1.0, radius=R)
    assert r.flags == ("no_contact",)
    assert np.isnan(r.W_ad_J_m2) and np.isnan(r.pull_off_force_N)
    assert np.isnan(r.E_star_two_point_Pa) and not r.W_ad_is_lower_bound
    row = r.as_row()
    assert row["flags"] == "no_contact"


def test_never_detaches():
    # the retract stops at half the jump-off distance (the paper's 15 µm limit)
    curve, t = adhesion_curve(np.random.default_rng(6), W=30e-3, E_star=80e3,
                              retract_fraction=0.5)
    assert not t["detached"]
    r = _run(curve)
    assert "pull_off_not_reached" in r.flags
    assert r.W_ad_is_lower_bound
    assert 0 < r.W_ad_J_m2 < t["W_J_m2"]
    assert np.isnan(r.E_star_two_point_Pa)
    assert r.as_row()["W_ad_is_lower_bound"] is True


def test_adhesion_without_pull_off_data_beyond_zero():
    # stops before the force even turns tensile: lower bound, no zero crossing
    curve, t = adhesion_curve(np.random.default_rng(7), W=20e-3, E_star=100e3,
                              retract_fraction=0.1)
    r = _run(curve)
    assert "pull_off_not_reached" in r.flags
    assert r.W_ad_is_lower_bound


def test_nans_in_a_channel_are_dropped():
    curve, t = adhesion_curve(np.random.default_rng(8), W=20e-3, E_star=100e3)
    arrays, k = _arrays(curve)
    arrays[1][::97] = np.nan          # approach force
    arrays[2][5::131] = np.inf        # retract height
    r = analyse_adhesion_arrays(*arrays, spring_constant=k, radius=R)
    assert r.flags == ("nan_removed",)
    assert r.W_ad_J_m2 == pytest.approx(t["W_J_m2"], rel=0.03)


def test_all_nan_channel_raises_naming_it():
    curve, _ = adhesion_curve(np.random.default_rng(9), W=20e-3, E_star=100e3)
    arrays, k = _arrays(curve)
    arrays[3][:] = np.nan
    with pytest.raises(ValueError, match="retract: channel 'vDeflection' has no finite values"):
        analyse_adhesion_arrays(*arrays, spring_constant=k, radius=R)


@pytest.mark.parametrize("k", [None, 0.0, -1.0, float("nan")])
def test_bad_spring_constant(k):
    curve, _ = adhesion_curve(np.random.default_rng(10), W=20e-3, E_star=100e3, points=200)
    arrays, _ = _arrays(curve)
    with pytest.raises(AdhesionError, match="spring constant"):
        analyse_adhesion_arrays(*arrays, spring_constant=k, radius=R)


def test_models_scale_w_ad():
    curve, t = adhesion_curve(np.random.default_rng(11), W=20e-3, E_star=100e3)
    w = {m: _run(curve, model=m).W_ad_J_m2 for m in ("jkr", "jkr_displacement", "dmt")}
    assert w["jkr_displacement"] == pytest.approx(w["jkr"] * 1.5 / (5 / 6))
    assert w["dmt"] == pytest.approx(w["jkr"] * 1.5 / 2.0)
    with pytest.raises(AdhesionError, match="unknown model"):
        _run(curve, model="hertz")


class _Source:
    """A minimal in-memory ChannelSource."""

    def __init__(self, channels: dict[str, np.ndarray]):
        self._c = channels

    def names(self):
        return tuple(self._c)

    def slots(self, name):
        return ("force",)

    def default_slot(self, name):
        return "force" if name == "vDeflection" else "nominal"

    def unit(self, name, slot):
        return "N" if name == "vDeflection" else "m"

    def values(self, name, slot):
        return self._c[name]


def _curve(kinds: list[str], k: float | None) -> Curve:
    wc, _ = adhesion_curve(np.random.default_rng(12), W=20e-3, E_star=100e3, points=300)
    segs = []
    for i, kind in enumerate(kinds):
        src = wc.segments[0 if kind == "extend" else -1].channels
        chans = {"height": np.asarray(src["height"]),
                 "vDeflection": np.asarray(src["vDeflection"])}
        segs.append(Segment(i, SegmentSettings(kind, num_points=300, duration=1.0),
                            _Source(chans)))
    return Curve(segs, CurveMetadata("memory", "test", spring_constant=k))


def test_no_retract_segment():
    with pytest.raises(AdhesionError, match="no retract segment"):
        analyse_adhesion(_curve(["extend", "pause"], 1.0), radius=R)
    with pytest.raises(AdhesionError, match="no extend"):
        analyse_adhesion(_curve(["retract"], 1.0), radius=R)


def test_missing_spring_constant_on_curve():
    with pytest.raises(AdhesionError, match="spring constant missing"):
        analyse_adhesion(_curve(["extend", "retract"], None), radius=R)
    # the piezo height is the fallback channel
    r = analyse_adhesion(_curve(["extend", "retract"], 1.0), radius=R)
    assert r.height_channel == "height" and np.isfinite(r.W_ad_J_m2)


def test_height_channel_priority():
    assert select_height_channel(["height", "strainGaugeHeight", "measuredHeight"],
                                 ["height", "measuredHeight"]) == "measuredHeight"
    assert select_height_channel(["height", "capacitiveSensorHeight", "strainGaugeHeight"],
                                 ["capacitiveSensorHeight", "height"]) == "capacitiveSensorHeight"
    assert select_height_channel(["height", "measuredHeight"], ["height"]) == "height"
    with pytest.raises(ValueError, match="no height channel"):
        select_height_channel(["vDeflection"], ["height"])


def test_pause_between_segments(tmp_path):
    curve, t = adhesion_curve(np.random.default_rng(13), W=40e-3, E_star=150e3, pause_s=3.0)
    path = write_jpk_force(tmp_path / "pause.jpk-force", curve)
    c = afmconfocal.load(path)[0]
    assert c.kinds == ("extend", "pause", "retract")
    r = analyse_adhesion(c, radius=R)
    assert r.height_channel == "measuredHeight" and r.flags == ()
    assert r.W_ad_J_m2 == pytest.approx(t["W_J_m2"], rel=0.03)


def test_stiff_small_contact_is_flagged_outside_jkr():
    # a 20 nm tip on a 1 GPa solid with W = 50 mJ/m²: λ ≈ 1.4, Maugis–Dugdale
    curve, t = adhesion_curve(np.random.default_rng(14), W=0.05, E_star=1e9, R=20e-9, gap=20e-9)
    arrays, k = _arrays(curve)
    r = analyse_adhesion_arrays(*arrays, spring_constant=k, radius=20e-9)
    assert r.regime == "Maugis-Dugdale" and 0.1 < r.maugis_lambda < 5
    assert r.flags == ("not_jkr_regime",)
    assert r.maugis_lambda == pytest.approx(1.16 * r.tabor)
