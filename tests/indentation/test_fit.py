"""Indentation fits against synthetic curves of known modulus (independent forward model)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import afmconfocal
from afmconfocal.indentation import (
    IndentationError,
    IndentationOptions,
    fit_approaches,
    fit_curves,
    fit_indentation,
    fit_indentation_arrays,
    modulus_map,
)
from afmconfocal.indentation.models import (
    Geometry,
    bottom_effect,
    force,
    jkr_force,
    shape_function,
)
from afmconfocal.synth.indentation_curves import approach_curve, reference_force

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"


def _fit(c, **kw):
    return fit_indentation_arrays(c.height_m, c.force_N, spring_constant=c.spring_constant,
                                  **kw)


# ----------------------------------------------------------------------------- models


@pytest.mark.parametrize("geom", [Geometry("hertz", 5e-6), Geometry("sneddon_sphere", 5e-6),
                                  Geometry("cone", half_angle_rad=0.35),
                                  Geometry("hertz", 5e-6, thickness_m=4e-6),
                                  Geometry("sneddon_sphere", 5e-6, thickness_m=3e-6,
                                           bonded=False)])
def test_shape_derivative_matches_finite_difference(geom):
    d = np.linspace(0.05e-6, 2e-6, 50)
    G, dG = shape_function(d, geom, 0.5)
    h = 1e-12
    fd = (shape_function(d + h, geom, 0.5)[0] - shape_function(d - h, geom, 0.5)[0]) / (2 * h)
    np.testing.assert_allclose(dG, fd, rtol=1e-5)


def test_models_against_independent_closed_forms():
    d = np.linspace(0, 2e-6, 101)
    for model, kw in (("hertz", {"radius": 5e-6}), ("sneddon_sphere", {"radius": 5e-6}),
                      ("cone", {"half_angle": 0.35}), ("flat_punch", {"radius": 2e-6})):
        geom = Geometry(model, kw.get("radius", float("nan")), kw.get("half_angle", float("nan")))
        ref = reference_force(d, E=7e3, nu=0.4, model=model, **kw)
        np.testing.assert_allclose(force(d, 7e3, geom, 0.4), ref, rtol=1e-7, atol=1e-18)


def test_sphere_is_hertz_at_small_depth_and_softer_deeper():
    R = 5e-6
    d = np.array([1e-15, 1e-9, 0.1 * R, 0.3 * R])
    ratio = force(d, 1.0, Geometry("sneddon_sphere", R)) / force(d, 1.0, Geometry("hertz", R))
    # the series 1 − δ/(10R) − (δ/R)²/840 + 11 (δ/R)³/15120 (Sneddon / nanite's approximation)
    x = d / R
    np.testing.assert_allclose(ratio, 1 - x / 10 - x**2 / 840 + 11 * x**3 / 15120
                               + 1357 * x**4 / 6652800, rtol=1e-6)


def test_dimitriadis_coefficients_at_nu_half():
    # the published ν = 0.5 polynomials (bonded and not bonded)
    chi = np.array([0.0, 0.5, 1.0])
    p, _ = bottom_effect(chi, 0.5, True)
    np.testing.assert_allclose(p, 1 + 1.133 * chi + 1.283 * chi**2 + 0.769 * chi**3
                               + 0.0975 * chi**4, rtol=2e-3)
    p, _ = bottom_effect(chi, 0.5, False)
    np.testing.assert_allclose(p, 1 + 0.884 * chi + 0.781 * chi**2 + 0.386 * chi**3
                               + 0.0048 * chi**4, rtol=2e-3)


def test_jkr_force_against_the_parametric_form():
    from afmconfocal.adhesion import jkr

    R, E, W = 5e-6, 2e4, 4e-3
    es = E / 0.75
    a_po = jkr.pull_off_radius(R=R, E_star=es, W=W)
    a = np.linspace(a_po * 1.001, 3 * a_po, 50)
    d = jkr.indentation_from_radius(a, R=R, E_star=es, W=W)
    np.testing.assert_allclose(jkr_force(d, E, W, radius=R),
                               jkr.force_from_radius(a, R=R, E_star=es, W=W), rtol=1e-8,
                               atol=1e-6 * jkr.pull_off_force(W, R=R))


def test_jkr_force_limits():
    R, E = 5e-6, 1e4
    d = np.linspace(0.2e-6, 1e-6, 5)
    # W → 0 is Hertz
    np.testing.assert_allclose(jkr_force(d, E, 1e-12, radius=R), force(d, E, Geometry("hertz", R)),
                               rtol=1e-3)
    # with adhesion the force at zero indentation is tensile
    assert jkr_force(np.array([0.0]), E, 5e-3, radius=R)[0] < 0


# ----------------------------------------------------------------------------- fits


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hertz_with_noise_tilt_and_offset_within_one_percent(seed):
    rng = np.random.default_rng(seed)
    c = approach_curve(rng, E=12e3, radius=5e-6, depth=0.5e-6, contact_point=21.3e-6,
                       noise_rel=0.005, tilt_N_per_m=2e-4, offset_N=3e-10)
    r = _fit(c, radius_m=5e-6)
    assert r.ok, r.flags
    assert r.E_Pa == pytest.approx(12e3, rel=0.01)
    assert r.contact_point_m == pytest.approx(c.contact_point_m, abs=10e-9)
    assert r.indentation_max_m == pytest.approx(c.indentation_max_m, rel=0.05)
    # the stated error is the right size: the miss is within 4 standard errors
    assert abs(r.E_Pa - 12e3) < 4 * r.E_err_Pa + 1.0
    assert r.fit_rms_N == pytest.approx(c.noise_N, rel=0.1)


@pytest.mark.parametrize("model,kw", [("sneddon_sphere", {"radius_m": 4e-6}),
                                      ("cone", {"half_angle_rad": 0.35}),
                                      ("flat_punch", {"radius_m": 1e-6})])
def test_other_geometries_within_one_percent(model, kw):
    rng = np.random.default_rng(4)
    synth = {"radius": kw.get("radius_m", 0.0), "half_angle": kw.get("half_angle_rad", 0.0)}
    c = approach_curve(rng, E=5e3, model=model, depth=1.5e-6, noise_rel=0.005,
                       tilt_N_per_m=1e-4, **synth)
    r = _fit(c, model=model, **kw)
    assert r.ok, r.flags
    assert r.E_Pa == pytest.approx(5e3, rel=0.01)
    assert r.contact_point_m == pytest.approx(c.contact_point_m, abs=20e-9)


@pytest.mark.parametrize("bonded", [True, False])
def test_bottom_effect_layer(bonded):
    rng = np.random.default_rng(7)
    R, h = 5e-6, 4e-6  # χ up to √(R δ)/h = 0.56
    c = approach_curve(rng, E=8e3, radius=R, thickness=h, bonded=bonded, depth=1e-6)
    r = _fit(c, radius_m=R, thickness_m=h, bonded=bonded)
    assert r.ok
    assert r.E_Pa == pytest.approx(8e3, rel=0.01)
    # without the correction the thin layer looks much stiffer
    naive = _fit(c, radius_m=R)
    assert naive.E_Pa > 8e3 * (1.3 if bonded else 1.2)


def test_fit_range_by_depth_and_by_force():
    rng = np.random.default_rng(11)
    # 0.5 % noise relative to the force at the range limits (the curve goes 4× deeper)
    c = approach_curve(rng, E=20e3, radius=5e-6, depth=2e-6, noise_rel=0.0006)
    rd = _fit(c, radius_m=5e-6, max_depth_m=0.5e-6)
    assert rd.indentation_max_m == pytest.approx(0.5e-6, abs=0.02e-6)
    assert rd.E_Pa == pytest.approx(20e3, rel=0.01)
    fmax = float(reference_force(np.array([0.8e-6]), E=20e3, nu=0.5, model="hertz",
                                 radius=5e-6)[0])
    rf = _fit(c, radius_m=5e-6, max_force_N=fmax)
    assert rf.indentation_max_m == pytest.approx(0.8e-6, abs=0.03e-6)
    assert rf.E_Pa == pytest.approx(20e3, rel=0.01)


def test_poisson_ratio_scales_E():
    rng = np.random.default_rng(5)
    c = approach_curve(rng, E=10e3, nu=0.3, radius=5e-6, noise_rel=0.002)
    r = _fit(c, radius_m=5e-6, poisson_ratio=0.3)
    assert r.E_Pa == pytest.approx(10e3, rel=0.01)
    r5 = _fit(c, radius_m=5e-6, poisson_ratio=0.5)
    assert r5.E_Pa / r.E_Pa == pytest.approx((1 - 0.25) / (1 - 0.09), rel=1e-6)


def test_contact_point_by_the_band_rule():
    rng = np.random.default_rng(9)
    c = approach_curve(rng, E=10e3, radius=5e-6, noise_rel=0.005)
    r = _fit(c, radius_m=5e-6, contact_point="threshold")
    assert r.contact_point_err_m == 0.0
    # the band rule picks the last in-band point: past the true contact (5σ band = 2.5 %
    # of the peak force: δ ≈ 0.025^(2/3) δmax = 85 nm), and so a stiffer E
    assert 0.02e-6 < c.contact_point_m - r.contact_point_m < 0.15e-6
    assert 10e3 < r.E_Pa < 13e3


def _expected_bias(depth_over_R: float, fit_model: str, data_model: str) -> float:
    """E_fit/E − 1 of a noise-free least-squares fit (scipy, E, contact point and offset
    free) of the fit model's closed form to the data model's, over δ ∈ [−0.2 δmax, δmax]."""
    from scipy.optimize import least_squares

    R = 5e-6
    dmax = depth_over_R * R
    d = np.linspace(-0.2 * dmax, dmax, 1201)
    y = reference_force(d, E=1.0, nu=0.5, model=data_model, radius=R)
    s = y.max()

    def res(p):
        return (reference_force(d - p[1] * dmax, E=p[0], nu=0.5, model=fit_model, radius=R)
                + p[2] * s - y) / s

    return float(least_squares(res, [1.0, 0.0, 0.0], x_scale=[0.1, 0.01, 0.01]).x[0] - 1)


@pytest.mark.parametrize("depth_over_R", [0.05, 0.4])
def test_cross_model_bias_is_the_expected_one(depth_over_R):
    """Data from the exact sphere fitted with Hertz (and vice versa): the bias is the one a
    noise-free scipy fit of the closed forms predicts — below 1 % inside Hertz's range
    (δ ≤ 0.05 R), several % deeper (Hertz too stiff a law for a sphere, so E too low)."""
    R = 5e-6
    rng = np.random.default_rng(3)
    sph = approach_curve(rng, E=10e3, model="sneddon_sphere", radius=R,
                         depth=depth_over_R * R, noise_rel=0.001)
    her = approach_curve(rng, E=10e3, model="hertz", radius=R, depth=depth_over_R * R,
                         noise_rel=0.001)
    b1 = _fit(sph, radius_m=R, model="hertz").E_Pa / 10e3 - 1
    b2 = _fit(her, radius_m=R, model="sneddon_sphere").E_Pa / 10e3 - 1
    e1 = _expected_bias(depth_over_R, "hertz", "sneddon_sphere")
    e2 = _expected_bias(depth_over_R, "sneddon_sphere", "hertz")
    assert e1 < 0 < e2
    # (the scipy fit samples δ uniformly, the curves are uniform in height: 0.6 % slack)
    assert b1 == pytest.approx(e1, abs=0.006)
    assert b2 == pytest.approx(e2, abs=0.006)
    if depth_over_R <= 0.05:
        assert abs(b1) < 0.01 and abs(b2) < 0.01
    else:
        assert b1 < -0.03


def test_batched_equals_one_by_one():
    rng = np.random.default_rng(21)
    curves = [approach_curve(rng, E=e, radius=5e-6, contact_point=cp, points=n)
              for e, cp, n in ((5e3, 20e-6, 800), (9e3, 21e-6, 1000), (30e3, 19e-6, 600))]
    opts = IndentationOptions(radius_m=5e-6)
    batch = fit_approaches([c.height_m for c in curves], [c.force_N for c in curves],
                           [c.spring_constant for c in curves], opts)
    for c, b in zip(curves, batch, strict=True):
        one = _fit(c, options=opts)
        assert b.E_Pa == pytest.approx(one.E_Pa, rel=1e-6)
        assert b.contact_point_m == pytest.approx(one.contact_point_m, abs=1e-12)
        assert abs(b.E_Pa - c.E_Pa) < 3 * b.E_err_Pa


# ----------------------------------------------------------------------------- hard cases


def test_no_contact_is_flagged_not_fitted():
    rng = np.random.default_rng(0)
    c = approach_curve(rng, E=10e3, radius=5e-6)
    n = c.height_m.size // 3  # only the far baseline part: the probe never touches
    r = _fit(approach_curve(rng, E=10e3, radius=5e-6).__class__(
        c.height_m[:n], c.force_N[:n], c.spring_constant, c.contact_point_m, 1e4, 0.0),
        radius_m=5e-6)
    assert "no_contact" in r.flags and not r.ok and np.isnan(r.E_Pa)


@pytest.mark.parametrize("seed", range(5))
def test_all_noise_curve_is_not_reported_as_a_modulus(seed):
    rng = np.random.default_rng(seed)
    h = np.linspace(25e-6, 20e-6, 1000)
    f = 1e-11 * rng.standard_normal(h.size)
    r = fit_indentation_arrays(h, f, spring_constant=0.05, radius_m=5e-6)
    assert not r.ok
    assert {"no_contact", "fit_unreliable", "too_few_points"} & set(r.flags)


def test_nan_points_are_dropped_and_flagged():
    rng = np.random.default_rng(2)
    c = approach_curve(rng, E=10e3, radius=5e-6)
    f = c.force_N.copy()
    f[::50] = np.nan
    r = fit_indentation_arrays(c.height_m, f, spring_constant=c.spring_constant, radius_m=5e-6)
    assert "nan_removed" in r.flags
    assert r.E_Pa == pytest.approx(10e3, rel=0.01)


@pytest.mark.parametrize("kw,match", [({"model": "pyramid", "radius_m": 1e-6}, "unknown"),
                                      ({"radius_m": -1.0}, "positive radius"),
                                      ({"radius_m": 1e-6, "poisson_ratio": 0.7}, "poisson"),
                                      ({"radius_m": 1e-6, "max_depth_m": 0}, "max_depth_m"),
                                      ({"model": "cone"}, "half-opening"),
                                      ({"model": "cone", "half_angle_rad": 0.3,
                                        "thickness_m": 1e-6}, "sphere models")])
def test_bad_options_name_the_problem(kw, match):
    with pytest.raises(IndentationError, match=match):
        IndentationOptions(**kw)


def test_bad_arrays_and_spring_constant():
    with pytest.raises(IndentationError, match="height has 3 points, force 2"):
        fit_indentation_arrays([1, 2, 3], [1, 2], spring_constant=0.1, radius_m=1e-6)
    with pytest.raises(IndentationError, match="spring constant"):
        fit_indentation_arrays([1, 2, 3], [1, 2, 3], spring_constant=0.0, radius_m=1e-6)


# ----------------------------------------------------------------------------- sample files


def test_sample_indentation_file():
    truth = json.loads((SAMPLE / "indentation_hertz.jpk-force.truth.json").read_text())
    with afmconfocal.load(SAMPLE / "indentation_hertz.jpk-force") as curves:
        r = fit_indentation(curves[0], radius_m=truth["radius_m"])
    assert r.ok
    assert r.E_Pa == pytest.approx(truth["youngs_modulus_Pa"], rel=0.01)
    # measuredHeight = piezo height + 1.5 µm in the generator
    assert r.contact_point_m == pytest.approx(truth["contact_height_m"] + 1.5e-6, abs=20e-9)


def test_sample_force_map_modulus_and_height_maps():
    truth = json.loads((SAMPLE / "map_4x4_tilted.jpk-force-map.truth.json").read_text())
    with afmconfocal.load(SAMPLE / "map_4x4_tilted.jpk-force-map") as curves:
        cl = list(curves)
        fits = fit_curves(cl, IndentationOptions(radius_m=8.5e-6))
        mm = modulus_map([c.metadata for c in cl], fits)
    assert mm.E_Pa.shape == (4, 4) and np.isfinite(mm.E_Pa).all()
    np.testing.assert_allclose(mm.E_Pa, 10e3, rtol=0.01)
    for t in truth["curves"]:
        col, row = t["grid_index"]
        assert mm.contact_point_m[row, col] == pytest.approx(t["contact_height_m"] + 1.5e-6,
                                                             abs=20e-9)
    assert mm.pixel_m == pytest.approx((5e-6, 5e-6))
    # the tilt of the surface: dz/dx = 0.05, dz/dy = −0.03
    gy, gx = np.gradient(mm.contact_point_m, 5e-6)
    assert np.median(gx) == pytest.approx(0.05, abs=1e-3)
    assert np.median(gy) == pytest.approx(-0.03, abs=1e-3)


@pytest.mark.parametrize("model,kw", [("hertz", {"radius": 5e-6, "tilt_N_per_m": 2e-4}),
                                      ("sneddon_sphere", {"radius": 4e-6, "depth": 1.5e-6})])
def test_standard_errors_are_calibrated(model, kw):
    """Over 80 curves the misses scatter as the stated standard errors say (the baseline
    tilt is fitted with E, so its uncertainty is in E_err)."""
    rng = np.random.default_rng(42)
    E = rng.uniform(3e3, 30e3, 80)
    curves = [approach_curve(rng, E=e, model=model, noise_rel=0.005, **kw) for e in E]
    fits = fit_approaches([c.height_m for c in curves], [c.force_N for c in curves], 0.05,
                          IndentationOptions(model=model, radius_m=kw["radius"]))
    z = (np.array([r.E_Pa for r in fits]) - E) / np.array([r.E_err_Pa for r in fits])
    assert 0.75 < z.std() < 1.3
    assert abs(z.mean()) < 0.4
    # and at 0.5 % noise the modulus is within 1 % for at least 95 % of the curves
    assert np.mean(np.abs(np.array([r.E_Pa for r in fits]) / E - 1) < 0.01) >= 0.95


def test_jkr_approach_fit_on_the_sample_adhesion_curves():
    """E* and W of the six JKR sample curves (lever in series, jump-in, tilt, 1 % noise)
    from their approach alone."""
    from afmconfocal.indentation import approach_arrays, fit_jkr_approach

    misses = []
    for path in sorted(SAMPLE.glob("adhesion_*.jpk-force")):
        t = json.loads(Path(str(path) + ".truth.json").read_text())
        with afmconfocal.load(path) as curves:
            h, f, k, _ = approach_arrays(curves[0])
        r = fit_jkr_approach(h, f, spring_constant=k, radius_m=t["radius_m"])
        assert r.flags == ()
        dE = r.E_Pa / 0.75 / t["E_star_Pa"] - 1
        dW = r.W_J_m2 / t["W_J_m2"] - 1
        assert abs(dE) < 0.03 and abs(dW) < 0.04, path.name
        assert abs(dE) < 5 * r.E_err_Pa / r.E_Pa and abs(dW) < 5 * r.W_err_J_m2 / r.W_J_m2
        assert r.contact_point_m == pytest.approx(t["surface_height_m"], abs=50e-9)
        misses.append(max(abs(dE), abs(dW)))
    assert len(misses) == 6 and sorted(misses)[4] < 0.005  # five of six within 0.5 %


def test_jkr_approach_without_contact():
    from afmconfocal.indentation import fit_jkr_approach

    rng = np.random.default_rng(1)
    h = np.linspace(25e-6, 20e-6, 500)
    r = fit_jkr_approach(h, 1e-11 * rng.standard_normal(500), spring_constant=0.5,
                         radius_m=5e-6)
    assert r.flags == ("no_contact",) and np.isnan(r.E_Pa)
    with pytest.raises(IndentationError, match="must be positive"):
        fit_jkr_approach(h, h, spring_constant=0.0, radius_m=5e-6)


def test_bad_curves_in_a_batch_do_not_spoil_the_good_one():
    import warnings

    rng = np.random.default_rng(0)
    c = approach_curve(rng, E=10e3, radius=5e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no All-NaN / divide warnings either
        good, empty, short = fit_approaches(
            [c.height_m, np.full(100, np.nan), c.height_m[:5]],
            [c.force_N, np.full(100, np.nan), c.force_N[:5]], 0.05,
            IndentationOptions(radius_m=5e-6))
    assert good.E_Pa == pytest.approx(10e3, rel=0.01) and good.ok
    assert "no_contact" in empty.flags and "nan_removed" in empty.flags
    assert not short.ok and np.isnan(short.E_Pa)


def test_non_square_serpentine_map_is_not_transposed(tmp_path):
    from afmconfocal.io.jpk.writer import WriterCurve, WriterSegment, write_jpk_force_map

    cols, rows, pitch = 5, 3, 2e-6
    rng = np.random.default_rng(3)
    curves, truth = [], {}
    for idx in range(cols * rows):
        row, kk = divmod(idx, cols)
        col = cols - 1 - kk if row % 2 else kk
        E = 4e3 + 2e3 * col + 500 * row
        c = approach_curve(rng, E=E, radius=5e-6, points=300, noise_rel=0.002)
        ext = {"vDeflection": c.force_N, "height": c.height_m}
        ret = {"vDeflection": c.force_N[::-1].copy(), "height": c.height_m[::-1].copy()}
        wc = WriterCurve([WriterSegment("extend", 1.0, ext), WriterSegment("retract", 1.0, ret)],
                         spring_constant=0.05, sensitivity=6e-8)
        wc.position, wc.position_index = ((col + 0.5) * pitch, (row + 0.5) * pitch), idx
        curves.append(wc)
        truth[(row, col)] = E
    path = write_jpk_force_map(tmp_path / "m.jpk-force-map", curves, grid_shape=(cols, rows),
                               grid_size=(cols * pitch, rows * pitch),
                               grid_center=(cols * pitch / 2, rows * pitch / 2),
                               back_and_forth=True)
    with afmconfocal.load(path) as loaded:
        cl = list(loaded)
        mm = modulus_map([c.metadata for c in cl], fit_curves(cl, IndentationOptions(
            radius_m=5e-6)))
    assert mm.E_Pa.shape == (rows, cols)
    for (row, col), E in truth.items():
        assert mm.E_Pa[row, col] == pytest.approx(E, rel=0.01)
    assert mm.extent_m == pytest.approx((0, cols * pitch, 0, rows * pitch))
