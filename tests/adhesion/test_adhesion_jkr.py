"""JKR/DMT closed forms of afmconfocal.adhesion.jkr against their textbook values."""

from __future__ import annotations

import numpy as np
import pytest

from afmconfocal.adhesion import jkr

R, E, W = 8.5e-6, 100e3, 20e-3
K = 4.0 / 3.0 * E


def test_zero_load_and_pull_off_radius():
    a0 = jkr.zero_load_radius(R=R, E_star=E, W=W)
    assert a0**3 == pytest.approx(6 * np.pi * W * R**2 / K, rel=1e-12)
    ac = jkr.pull_off_radius(R=R, E_star=E, W=W)
    assert ac**3 == pytest.approx(a0**3 / 4, rel=1e-12)
    # the closed-form a(F) gives a0 at F = 0 and a_c at the pull-off
    assert jkr.contact_radius(0.0, R=R, E_star=E, W=W) == pytest.approx(a0, rel=1e-12)
    f_c = -1.5 * np.pi * W * R
    assert jkr.contact_radius(f_c, R=R, E_star=E, W=W) == pytest.approx(ac, rel=1e-9)
    # F(a) vanishes at a0 and is minimal (−3/2 πWR) at a_c
    assert jkr.force_from_radius(a0, R=R, E_star=E, W=W) == pytest.approx(0.0, abs=1e-18)
    a = np.linspace(0.2 * a0, 2 * a0, 200001)
    f = jkr.force_from_radius(a, R=R, E_star=E, W=W)
    assert a[np.argmin(f)] == pytest.approx(ac, rel=1e-4)
    assert f.min() == pytest.approx(f_c, rel=1e-9)


def test_indentations():
    a0 = jkr.zero_load_radius(R=R, E_star=E, W=W)
    ac = jkr.pull_off_radius(R=R, E_star=E, W=W)
    d0 = jkr.zero_load_indentation(R=R, E_star=E, W=W)
    dc = jkr.pull_off_indentation(R=R, E_star=E, W=W)
    assert d0 == pytest.approx(a0**2 / (3 * R), rel=1e-12)
    assert dc == pytest.approx(-(ac**2) / (3 * R), rel=1e-12)
    # δ(a) = a²/R − √(2πWa/E*) agrees with both
    assert jkr.indentation_from_radius(a0, R=R, E_star=E, W=W) == pytest.approx(d0, rel=1e-12)
    assert jkr.indentation_from_radius(ac, R=R, E_star=E, W=W) == pytest.approx(dc, rel=1e-12)
    # δ(F) closed form is the inverse of the parametric (F(a), δ(a)) on the stable branch
    a = np.linspace(ac, 3 * a0, 50)
    f = jkr.force_from_radius(a, R=R, E_star=E, W=W)
    np.testing.assert_allclose(jkr.indentation_from_force(f, R=R, E_star=E, W=W),
                               jkr.indentation_from_radius(a, R=R, E_star=E, W=W),
                               rtol=1e-6, atol=1e-13)
    # large loads: Hertz limit δ → (3F/(4E*√R))^{2/3} within a few %
    f_big = 1e3 * 1.5 * np.pi * W * R
    hertz = (3 * f_big / (4 * E * np.sqrt(R))) ** (2 / 3)
    assert jkr.indentation_from_force(f_big, R=R, E_star=E, W=W) == pytest.approx(hertz, rel=0.05)


def test_two_point_modulus_inverts_the_closed_forms():
    assert jkr.TWO_POINT_CONSTANT == pytest.approx(0.9532, abs=1e-4)
    for e, w in [(50e3, 5e-3), (100e3, 20e-3), (200e3, 50e-3)]:
        dd = (jkr.zero_load_indentation(R=R, E_star=e, W=w)
              - jkr.pull_off_indentation(R=R, E_star=e, W=w))
        ac = jkr.pull_off_radius(R=R, E_star=e, W=w)
        assert dd == pytest.approx(ac**2 / R * (1 + 4 ** (2 / 3)) / 3, rel=1e-12)
        f_ad = jkr.pull_off_force(w, R=R)
        assert jkr.two_point_modulus(f_ad, dd, R=R) == pytest.approx(e, rel=1e-12)
    assert np.isnan(jkr.two_point_modulus(1e-9, -1e-9, R=R))


@pytest.mark.parametrize("model, chi", [("jkr", 1.5), ("jkr_displacement", 5 / 6), ("dmt", 2.0)])
def test_work_of_adhesion_models(model, chi):
    f_ad = chi * np.pi * W * R
    assert jkr.pull_off_force(W, R=R, model=model) == pytest.approx(f_ad)
    assert jkr.work_of_adhesion(f_ad, R=R, model=model) == pytest.approx(W)
    assert jkr.work_of_adhesion(-f_ad, R=R, model=model) == pytest.approx(W)
    with pytest.raises(ValueError, match="unknown adhesion model"):
        jkr.work_of_adhesion(f_ad, R=R, model="hertz")


def test_tabor_maugis_regime():
    mu = jkr.tabor_parameter(R=R, W=W, E_star=E, z0=0.3e-9)
    assert mu == pytest.approx((R * W**2 / (E**2 * 0.3e-9**3)) ** (1 / 3))
    assert jkr.maugis_lambda(mu) == pytest.approx(1.16 * mu)
    assert jkr.adhesion_regime(jkr.maugis_lambda(mu)) == "JKR"  # soft colloidal probe
    # a sharp tip (R = 20 nm, W = 50 mJ/m²) on a stiff solid (E* = 100 GPa): μ_T ≈ 0.057 → DMT;
    # on a 1 GPa polymer: μ_T ≈ 1.23 → Maugis–Dugdale
    mu_hard = jkr.tabor_parameter(R=20e-9, W=0.05, E_star=100e9, z0=0.3e-9)
    assert mu_hard == pytest.approx(0.057, rel=0.01)
    assert jkr.adhesion_regime(jkr.maugis_lambda(mu_hard)) == "DMT"
    mu_mid = jkr.tabor_parameter(R=20e-9, W=0.05, E_star=1e9, z0=0.3e-9)
    assert jkr.adhesion_regime(jkr.maugis_lambda(mu_mid)) == "Maugis-Dugdale"
    assert jkr.adhesion_regime(0.05) == "DMT"
    assert jkr.adhesion_regime(5.0) == "JKR"
    assert jkr.adhesion_regime(float("nan")) == "unknown"
