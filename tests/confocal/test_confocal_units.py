"""Analytic checks: axial scale formulas, circle fits, far-field fit, dark-line filter."""

from __future__ import annotations

import numpy as np
import pytest

from afmconfocal.confocal.axial import (
    DEFAULT_AXIAL_SCALE,
    axial_scale_factor,
    calibrate_axial_scale,
)
from afmconfocal.confocal.folds import dark_line_response
from afmconfocal.confocal.sphere import (
    fit_axial_ratio,
    fit_circle_geometric,
    fit_circle_taubin,
    ransac_circle,
)
from afmconfocal.confocal.surface import column_surface, far_field_level


@pytest.mark.parametrize("method, na, expected", [
    ("paraxial", 0.85, 1.410), ("visser", 0.85, 2.136), ("diel_median", 0.85, 1.485),
    ("lyakin", 0.85, 1.642), ("loginov_critical", 0.85, 1.660), ("lyakin", 0.75, 1.559),
    ("visser", 0.75, 1.805), ("loginov_critical", 0.95, 1.868)])
def test_axial_scale_factors_match_the_reference_table(method, na, expected) -> None:
    assert axial_scale_factor(na, 1.41, 1.0, method) == pytest.approx(expected, abs=0.0015)


def test_default_axial_scale_and_calibration() -> None:
    assert DEFAULT_AXIAL_SCALE == pytest.approx(1.642, abs=1e-3)
    cal = calibrate_axial_scale(np.full(10, 8.5e-6 * 1.5 / 1.41), 8.5e-6, 1.41)
    assert cal.estimated == pytest.approx(1.5) and not cal.mismatch
    cal = calibrate_axial_scale(np.full(10, 8.5e-6 * 1.64 / 1.0), 8.5e-6, 1.0)
    assert cal.mismatch and cal.estimated == pytest.approx(1.64)
    with pytest.raises(ValueError):
        axial_scale_factor(1.2)


def _arc(half_deg, R=8.5e-6, xc=3e-6, zc=-2e-6, n=60):
    t = np.deg2rad(np.linspace(-half_deg, half_deg, n))
    return xc + R * np.sin(t), zc + R * np.cos(t)   # lower cap, z downward


def test_circle_fits_on_an_exact_short_arc() -> None:
    x, z = _arc(25)
    xc, zc, r = fit_circle_taubin(x, z)
    assert (xc, zc, r) == pytest.approx((3e-6, -2e-6, 8.5e-6), abs=1e-12)
    out = fit_circle_geometric(x, z, 2.9e-6, -2.3e-6, 8.5e-6, fix_radius=True)
    assert out[:2] == pytest.approx((3e-6, -2e-6), abs=1e-12)
    out = fit_circle_geometric(x, z, 2.9e-6, -2.3e-6, 8e-6, fix_radius=False)
    assert out[2] == pytest.approx(8.5e-6, abs=1e-11)


def test_fixed_radius_ransac_ignores_a_flat_free_surface() -> None:
    x, z = _arc(25)
    xf = np.linspace(-15e-6, 20e-6, 200)
    keep = np.abs(xf - 3e-6) > 4e-6
    xs = np.concatenate([x, xf[keep]])
    zs = np.concatenate([z, np.full(keep.sum(), -2e-6 + 8.5e-6 * np.cos(np.deg2rad(25)))])
    fit = ransac_circle(xs, zs, radius=8.5e-6, threshold=0.05e-6, n_trials=300)
    assert fit.success and fit.radius_fixed
    assert (fit.xc, fit.zc) == pytest.approx((3e-6, -2e-6), abs=1e-9)
    free = ransac_circle(x + 0, z, threshold=0.05e-6, n_trials=300)
    assert free.radius == pytest.approx(8.5e-6, rel=1e-6)


def test_axial_ratio_of_a_squashed_cap() -> None:
    x, z = _arc(35)
    k = 1.64 / 1.41
    zo = -2e-6 + (z + 2e-6) / k        # imaged with too small an axial scale
    assert fit_axial_ratio(x, zo, 8.5e-6, 3.1e-6, -1.9e-6) == pytest.approx(k, rel=1e-6)


def test_far_field_one_over_r() -> None:
    x = np.linspace(0, 50e-6, 251)
    r = np.abs(x - 25e-6)
    z = 24e-6 + np.where(r > 5e-6, 2e-12 / np.maximum(r, 1e-9), np.nan)
    ff = far_field_level(x, z, 25e-6, 4e-6)
    assert ff.method == "1/r" and ff.z_inf_m == pytest.approx(24e-6, abs=1e-12)
    assert ff.c_m2 == pytest.approx(2e-12, rel=1e-6)
    assert far_field_level(x, z, 25e-6, 4e-6, correct=False).z_inf_m > 24.05e-6


def test_column_surface_subpixel_and_rim_skipped() -> None:
    nz, nx = 60, 5
    rows = np.arange(nz)[:, None] * np.ones(nx)
    norm = np.clip((rows - 30.3) / 8 + 0.5, 0, 1).astype(np.float32)   # 0.5 crossed at 30.3
    norm[10:12] = 1.0                                                # a thin bright rim
    s = column_surface(norm, min_run=3)
    np.testing.assert_allclose(s, 30.3, atol=1e-6)


def test_dark_line_response_is_about_the_contrast() -> None:
    img = np.ones((80, 80), np.float32)
    rr, cc = np.mgrid[0:80, 0:80]
    img -= 0.6 * np.exp(-((cc - 40) ** 2) / (2 * 1.5 ** 2)).astype(np.float32)
    resp = dark_line_response(img, 1.5)
    assert 0.2 < resp[40, 40] < 0.8
    assert resp[40, 10] < 1e-3
