"""Material and element consistency: tangents by finite differences, patch test."""

import numpy as np
import pytest
from fem_test_meshes import distorted_mesh

from fem.core.mesh import substrate_mesh
from fem.physics.material import log_strain_xx, neo_hooke_isochoric
from fem.physics.solid import NearlyIncompressibleSolid
from fem.solve.solver import Model, SolverOptions, newton


def test_fem_material_tangent_matches_finite_differences():
    rng = np.random.default_rng(0)
    F = np.eye(2).ravel() + 0.3 * rng.standard_normal((5, 4))
    F[:, 0] += 0.5  # keep det F > 0
    psi, P, A = neo_hooke_isochoric(F, 2.0)
    eps = 1e-6
    for k in range(4):
        dF = eps * np.eye(4)[k]
        pp, Pp, _ = neo_hooke_isochoric(F + dF, 2.0)
        pm, Pm, _ = neo_hooke_isochoric(F - dF, 2.0)
        np.testing.assert_allclose((pp - pm) / (2 * eps), P[:, k], rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose((Pp - Pm) / (2 * eps), A[:, :, k], rtol=1e-6, atol=1e-8)


def test_fem_log_strain_uniaxial_and_shear():
    lam = 1.3
    F = np.array([lam, 0.0, 0.0, 1 / lam])
    assert log_strain_xx(F) == pytest.approx(np.log(lam), rel=1e-12)
    # simple shear: B = [[1 + g^2, g], [g, 1]]; check against an eigen-decomposition
    g = 0.7
    F = np.array([1.0, g, 0.0, 1.0])
    w, v = np.linalg.eigh(np.array([[1 + g * g, g], [g, 1.0]]))
    ref = 0.5 * (v @ np.diag(np.log(w)) @ v.T)[0, 0]
    assert log_strain_xx(F) == pytest.approx(ref, rel=1e-12)


def test_fem_solid_tangent_and_energy_consistent():
    m = distorted_mesh()
    solid = NearlyIncompressibleSolid(m, 1.0, 100.0)
    rng = np.random.default_rng(1)
    u = 0.03 * rng.standard_normal(m.n_dofs)
    ev = solid.evaluate(u)
    rows, cols = solid.pattern()
    import scipy.sparse as sp

    K = sp.coo_matrix((ev.matrix, (rows, cols)), shape=(m.n_dofs,) * 2).tocsr()
    v = rng.standard_normal(m.n_dofs)
    eps = 1e-6
    ep, em = solid.evaluate(u + eps * v, False), solid.evaluate(u - eps * v, False)
    assert (ep.energy - em.energy) / (2 * eps) == pytest.approx(ev.vector @ v, rel=1e-7)
    np.testing.assert_allclose((ep.vector - em.vector) / (2 * eps), K @ v, rtol=1e-6,
                               atol=1e-7 * np.abs(K @ v).max())
    assert abs(K - K.T).max() < 1e-10 * abs(K).max()


@pytest.mark.parametrize("Fbar", [[1.25, 0.3, 0.0, 0.8], [0.7, -0.2, 0.1, 1.0 / 0.7 + 0.03]])
def test_fem_patch_test_homogeneous_deformation(Fbar):
    """Affine boundary displacements on a distorted mesh give the exact affine solution."""
    m = distorted_mesh()
    mu, kappa = 1.0, 50.0
    solid = NearlyIncompressibleSolid(m, mu, kappa)
    F = np.array(Fbar)
    Fm = F.reshape(2, 2)
    u_exact = (m.points @ (Fm - np.eye(2)).T).ravel()
    boundary = np.unique(np.concatenate([m.top, m.bottom, m.left, m.right]))
    fixed = np.concatenate([2 * boundary, 2 * boundary + 1])
    model = Model([solid], m.n_dofs, fixed, linear_solver="superlu")
    free = model.free
    rng = np.random.default_rng(7)
    u0 = u_exact.copy()
    u0[free] += 0.02 * rng.standard_normal(free.sum())
    res = newton(model, u0, SolverOptions(rtol=1e-12, force_floor=1e-12, max_iterations=20))
    assert res.success, res.message
    np.testing.assert_allclose(res.u, u_exact, atol=1e-10)
    # stresses: uniform, equal to the analytic first Piola stress incl. the pressure
    _, P_iso, _ = neo_hooke_isochoric(F, mu, tangent=False)
    J = F[0] * F[3] - F[1] * F[2]
    cof = np.array([F[3], -F[2], -F[1], F[0]])
    P = P_iso + kappa * (J - 1) * cof
    f = solid.fields(res.u)
    np.testing.assert_allclose(f["Jbar"], J, rtol=1e-12)
    # reaction on the right face = P . N * height, N = (1, 0)
    r = solid.evaluate(res.u, matrix=False).vector.reshape(-1, 2)
    right = m.right
    height = m.ys[-1] - m.ys[0]
    np.testing.assert_allclose(r[right].sum(axis=0), [P[0] * height, P[2] * height],
                               rtol=1e-9, atol=1e-12)


def test_fem_det_F_guard_rejects_inverted_state():
    m = substrate_mesh(2.0, 1.0, 0.5, (-1.0, 1.0), 1.0, growth=1.3, h_max=1.0)
    solid = NearlyIncompressibleSolid(m, 1.0, 100.0)
    u = np.zeros(m.n_dofs)
    top = m.top[m.nx // 2]
    u[2 * top + 1] = -1.2  # push one surface node through the element below it
    assert solid.min_det_F(u) < 0
    with pytest.raises(FloatingPointError):
        solid.evaluate(u)
