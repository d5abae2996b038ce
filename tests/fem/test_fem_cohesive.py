"""Cohesive law and item: bilinear shape, W_ad, irreversibility, compression, limits,
consistent tangent; Prony overstress limits and relaxation."""

import numpy as np
import pytest

from fem.core.mesh import substrate_mesh
from fem.physics.cohesive import bilinear_traction
from fem.physics.solid import NearlyIncompressibleSolid
from fem.physics.viscoelastic import PronyOverstress

S, DF, K = 5.5e3, 2e-6, 2e11


def monotonic(dn_path, ds_path):
    dmax = D = Dv = np.zeros(1)
    out = []
    for dn, ds in zip(dn_path, ds_path, strict=True):
        Tn, Ts, psi, dmax, D, Dv = bilinear_traction(np.array([dn]), np.array([ds]), dmax, D,
                                                     Dv, S, DF, K)
        out.append((Tn[0], Ts[0], psi[0], D[0]))
    return np.array(out)


def test_fem_cohesive_bilinear_normal_energy_and_strength():
    d = np.linspace(0, 2.2 * DF, 20001)
    r = monotonic(d, 0 * d)
    assert r[:, 0].max() == pytest.approx(S, rel=1e-3)
    assert d[np.argmax(r[:, 0])] == pytest.approx(S / K, rel=1e-3)
    assert np.all(r[d >= DF, 0] == 0) and r[-1, 3] == 1.0
    W = np.trapezoid(r[:, 0], d)
    assert W == pytest.approx(0.5 * S * DF, rel=1e-3)  # W_ad = sigma_max delta_f / 2
    assert r[-1, 2] == pytest.approx(0.5 * S * DF, rel=1e-3)  # the potential, too


def test_fem_cohesive_shear_max_stress_and_mixed_onset():
    d = np.linspace(0, DF, 20001)
    r = monotonic(0 * d, d)
    assert np.abs(r[:, 1]).max() == pytest.approx(S, rel=1e-3)
    # 45 degree mix: max-stress onset when K max(dn, ds) = sigma
    r = monotonic(d, d)
    k = np.argmax(r[:, 0])
    assert d[k] == pytest.approx(S / K, rel=1e-3)


def test_fem_cohesive_irreversible_and_no_damage_in_compression():
    z = np.zeros(1)
    half = 0.5 * DF
    _, _, _, dmax, D, Dv = bilinear_traction(np.array([half]), z, z, z, z, S, DF, K)
    assert 0 < D[0] < 1
    # unloading: secant, damage kept
    Tn, _, _, dmax2, D2, _ = bilinear_traction(np.array([0.2 * half]), z, dmax, D, Dv, S, DF, K)
    assert D2[0] == D[0] and dmax2[0] == dmax[0]
    assert Tn[0] == pytest.approx((1 - D[0]) * K * 0.2 * half)
    # normal compression: no traction from the interface (the probe contact carries it), no damage
    Tn, Ts, _, _, D3, _ = bilinear_traction(np.array([-10 * DF]), z, z, z, z, S, DF, K)
    assert Tn[0] == 0 and Ts[0] == 0 and D3[0] == 0


def test_fem_cohesive_zero_strength_is_no_adhesion():
    d = np.linspace(-1e-6, 1e-6, 11)
    Tn, Ts, *_ = bilinear_traction(d, d[::-1], 0 * d, 0 * d, 0 * d, 1e-12, DF, K)
    assert np.abs(Tn).max() < 1e-9 and np.abs(Ts).max() < 1e-9


def test_fem_cohesive_viscous_regularisation_lags_damage():
    z = np.zeros(1)
    _, _, _, _, D, Dv = bilinear_traction(np.array([0.5 * DF]), z, z, z, z, S, DF, K,
                                          eta=1.0, dt=0.1)
    assert Dv[0] == pytest.approx(D[0] * 0.1 / 1.1)


def _shear_state(gamma):
    mesh = substrate_mesh(1e-6, 1e-6, 1e-6, (-1, 1), 1.0, 1.15, 1.0)
    u = np.zeros(mesh.n_dofs)
    y = mesh.points[:, 1] + 1e-6
    u[0::2] = gamma * y
    return mesh, u


def test_fem_prony_zero_moduli_add_nothing():
    mesh, u = _shear_state(0.3)
    solid = NearlyIncompressibleSolid(mesh, 1.89e3, 1e7)
    visco = PronyOverstress(solid, [0.0, 0.0], [0.1, 1.0])
    visco.update(0.5)
    ev = visco.evaluate(u)
    assert np.abs(ev.vector).max() == 0 and np.abs(ev.matrix).max() == 0 and ev.energy == 0


def test_fem_prony_step_shear_relaxes_as_G_of_t():
    G_inf, Gi, tau = 1.89e3, np.array([31.3e3, 2.65e3]), np.array([0.0021, 0.249])
    gamma = 0.5
    mesh, u = _shear_state(gamma)
    solid = NearlyIncompressibleSolid(mesh, G_inf, 1e9)
    visco = PronyOverstress(solid, Gi, tau)
    visco.update(0.0)
    visco.commit(0 * u)
    t = 1e-6
    visco.update(t)  # ramp over 1 us, then hold with growing steps
    visco.commit(u)
    for t in np.geomspace(2e-6, 0.1, 400):
        visco.update(t)
        visco.commit(u)
    F = solid.deformation_gradient(u)
    sigma12_visc = (F[..., 0] * (visco.h[:, ..., 1] * Gi[:, None, None]).sum(0)
                    + F[..., 1] * (visco.h[:, ..., 3] * Gi[:, None, None]).sum(0)).mean()
    expected = gamma * (Gi * np.exp(-t / tau)).sum()  # sigma_12 = G(t) gamma, visco part
    assert sigma12_visc == pytest.approx(expected, rel=1e-2)
