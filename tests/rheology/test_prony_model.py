"""Model functions: kernels, limits, derivatives, and G(t) against G', G''."""

from __future__ import annotations

import numpy as np
import pytest

from afmconfocal.rheology.prony import (
    SYLGARD60,
    PronySeries,
    design_matrix,
    dlntau_design_matrix,
    loss_kernel,
    storage_kernel,
)


def test_kernels_finite_at_extremes():
    x = np.array([1e-300, 1e-8, 1.0, 1e8, 1e300])
    s, lk = storage_kernel(x), loss_kernel(x)
    assert np.all(np.isfinite(s)) and np.all(np.isfinite(lk))
    np.testing.assert_allclose(s[[1, 2, 3]], [1e-16, 0.5, 1 - 1e-16], rtol=1e-12)
    np.testing.assert_allclose(lk[[1, 2, 3]], [1e-8, 0.5, 1e-8], rtol=1e-12)


def test_published_series_values():
    s = SYLGARD60
    assert s.G0_Pa == pytest.approx(38188.0)
    assert s.g_rel.sum() == pytest.approx(0.9505, abs=1e-4)
    # README of the shared data: G' runs 2.06-8.20 kPa and G'' 0.114-6.50 kPa over 0.01-100 rad/s
    assert s.storage(0.01) == pytest.approx(2058.4, rel=1e-3)
    assert s.storage(100.0) == pytest.approx(8200, rel=2e-3)
    assert s.loss(0.01) == pytest.approx(114.58, rel=1e-3)
    assert s.relaxation(0.0) == pytest.approx(s.G0_Pa)
    assert s.relaxation(1e9) == pytest.approx(s.G_inf_Pa)
    assert s.storage(1e12) == pytest.approx(s.G0_Pa)


def test_design_matrix_matches_series():
    s = SYLGARD60
    w = np.logspace(-2, 2, 7)
    a = design_matrix(s.tau_s, omega_rad_s=w)
    np.testing.assert_allclose(a @ s.coefficients, np.concatenate([s.storage(w), s.loss(w)]))
    t = np.logspace(-3, 3, 9)
    np.testing.assert_allclose(design_matrix(s.tau_s, t_s=t) @ s.coefficients, s.relaxation(t))


@pytest.mark.parametrize(
    "kw", [{"omega_rad_s": np.logspace(-2, 2, 9)}, {"t_s": np.logspace(-2, 2, 9)}]
)
def test_dlntau_is_the_derivative(kw):
    tau = np.array([0.01, 0.3, 20.0])
    h = 1e-6
    fd = (design_matrix(tau * np.exp(h), plateau=False, **kw)
          - design_matrix(tau * np.exp(-h), plateau=False, **kw)) / (2 * h)
    np.testing.assert_allclose(dlntau_design_matrix(tau, **kw), fd, atol=1e-8)


def test_loss_from_relaxation_by_fourier_integral():
    # G''(w) = w * int_0^inf (G(t) - G_inf) cos(wt) dt, checked by quadrature for one mode
    s = PronySeries(10.0, np.array([5.0]), np.array([2.0]))
    w = 0.7
    t = np.linspace(0, 200, 400001)
    val = w * np.trapezoid((s.relaxation(t) - s.G_inf_Pa) * np.cos(w * t), t)
    assert val == pytest.approx(float(s.loss(w)), rel=1e-6)


def test_series_validation_and_sorting():
    s = PronySeries(1.0, [3.0, 2.0], [10.0, 0.1])
    np.testing.assert_allclose(s.tau_s, [0.1, 10.0])
    np.testing.assert_allclose(s.G_Pa, [2.0, 3.0])
    with pytest.raises(ValueError):
        PronySeries(1.0, [1.0], [-1.0])
    with pytest.raises(ValueError):
        PronySeries(1.0, [1.0, 2.0], [1.0])
