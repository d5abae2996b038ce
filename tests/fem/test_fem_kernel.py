"""The one element kernel (:func:`fem.core.element.element_response`) and the three continuum
items that call it (substrate, stiff layer, Prony overstress), on both elements: the residual
is the gradient of the energy and the tangent the gradient of the residual (central finite
differences at a random deformed state of a distorted mesh), and the kernel of a linear law
is exact (affine energy, ``K u = f``)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from fem_test_meshes import distorted_mesh

from fem.core.element import element_response, quad_geometry
from fem.core.mesh import Mesh
from fem.physics.layer import StiffLayer
from fem.physics.solid import make_solid
from fem.physics.viscoelastic import PronyOverstress


def _item(kind: str, element: str, mesh: Mesh, u_hist: np.ndarray):
    solid = make_solid(mesh, 1.3, 150.0, element, 0.7)
    if kind == "solid":
        return solid  # fresh: its tangent's pressure is the exact one
    if kind == "layer":
        return StiffLayer(mesh, 1.3, 0.9, 5.0, element, 0.7)
    prony = PronyOverstress(solid, [0.4, 0.9], [0.5, 3.0])
    prony.update(0.3)
    prony.commit(u_hist)  # a non-zero history stress S_hist
    prony.update(0.7)
    return prony


@pytest.mark.parametrize("element", ["q1p0", "q1p0r"])
@pytest.mark.parametrize("kind", ["solid", "layer", "prony"])
def test_fem_kernel_items_residual_and_tangent_are_derivatives(kind, element):
    m = distorted_mesh()
    rng = np.random.default_rng(11)
    u_hist = 0.03 * rng.standard_normal(m.n_dofs)
    u = u_hist + 0.02 * rng.standard_normal(m.n_dofs)
    item = _item(kind, element, m, u_hist)
    if kind == "prony":
        S, _ = item._history_stress()
        assert np.abs(S).max() > 1e-3  # the history term is exercised
    ev = item.evaluate(u)
    rows, cols = item.pattern()
    K = sp.coo_matrix((ev.matrix, (rows, cols)), shape=(m.n_dofs,) * 2).tocsr()
    assert abs(K - K.T).max() < 1e-10 * abs(K).max()
    eps = 1e-6
    for seed in (5, 6):
        v = np.random.default_rng(seed).standard_normal(m.n_dofs)
        ep, em = item.evaluate(u + eps * v, False), item.evaluate(u - eps * v, False)
        assert (ep.energy - em.energy) / (2 * eps) == pytest.approx(ev.vector @ v, rel=1e-7)
        Kv = K @ v
        np.testing.assert_allclose((ep.vector - em.vector) / (2 * eps), Kv, rtol=1e-6,
                                   atol=1e-7 * np.abs(Kv).max())


@pytest.mark.parametrize("rule", ["2x2", "centre"])
def test_fem_kernel_linear_law_is_exact(rule):
    """``psi = c |F - I|^2 / 2`` (P = c (F - I), A = c I): for affine ``u`` the energy is
    ``psi`` times the mesh area, and for any ``u`` the element forces are ``K_e u_e``."""
    m = distorted_mesh()
    geo = quad_geometry(m.points, m.cells, rule)
    c = 2.5

    def law(F, tangent):
        E = F.copy()
        E[..., 0] -= 1.0
        E[..., 3] -= 1.0
        A = np.broadcast_to(c * np.eye(4), F.shape + (4,)) if tangent else None
        return 0.5 * c * (E * E).sum(-1), c * E, A

    H = np.array([[0.1, -0.3], [0.2, 0.05]])
    res = element_response(geo, (m.points @ H.T).ravel(), law)
    area = (m.xs[-1] - m.xs[0]) * (m.ys[-1] - m.ys[0])
    assert res.energy == pytest.approx(0.5 * c * (H * H).sum() * area, rel=1e-12)
    np.testing.assert_allclose(res.F, np.broadcast_to(np.eye(2) + H, res.F.shape[:2] + (2, 2))
                               .reshape(res.F.shape), atol=1e-13)
    u = np.random.default_rng(2).standard_normal(m.n_dofs)
    res = element_response(geo, u, law)
    ue = u[geo.dofs]
    np.testing.assert_allclose(np.einsum("eij,ej->ei", res.stiffness, ue), res.forces,
                               rtol=1e-12, atol=1e-12 * np.abs(res.forces).max())
    assert element_response(geo, u, law, matrix=False).stiffness is None


def _assert_same(evaluations_a, evaluations_b):
    """Energies, residuals and tangents equal to 1e-12 of their largest value."""
    for a, b in zip(evaluations_a, evaluations_b, strict=True):
        assert b.energy == pytest.approx(a.energy, rel=1e-12)
        np.testing.assert_allclose(b.vector, a.vector, rtol=0,
                                   atol=1e-12 * np.abs(a.vector).max())
        assert (a.matrix is None) == (b.matrix is None)
        if a.matrix is not None:
            np.testing.assert_allclose(b.matrix, a.matrix, rtol=0,
                                       atol=1e-12 * np.abs(a.matrix).max())


@pytest.mark.parametrize("element", ["q1p0", "q1p0r"])
def test_fem_kernel_compiled_equals_numpy(element):
    """The compiled kernel (:mod:`fem.physics.continuum_kernel`, numba) gives the numpy
    kernel's energy, residual and tangent to rounding: the substrate fresh and with the
    linearised pressure of a previous tangent evaluation, the Prony overstress with a
    history stress, and the same error for an inverted element."""
    pytest.importorskip("numba", reason="the compiled kernel needs numba (extra 'fast')")
    m = distorted_mesh()
    rng = np.random.default_rng(21)
    u0 = 0.03 * rng.standard_normal(m.n_dofs)
    u1 = u0 + 0.02 * rng.standard_normal(m.n_dofs)
    solid_out, prony_out = {}, {}
    for kernel in ("numpy", "numba"):
        solid = make_solid(m, 1.3, 150.0, element, 0.7)
        solid.kernel = kernel
        solid_out[kernel] = [solid.evaluate(u0), solid.evaluate(u1), solid.evaluate(u1, False)]
        solid.commit(u1)
        solid_out[kernel].append(solid.evaluate(u0))  # pressure linearised about u1
        prony = _item("prony", element, m, u0)
        prony.solid.kernel = kernel
        prony_out[kernel] = [prony.evaluate(u1), prony.evaluate(u1, False)]
        bad = (m.points @ np.diag([1.0, -3.0])).ravel()  # F = diag(2, -2): det F < 0
        with pytest.raises(FloatingPointError, match="det F <= 0"):
            solid.evaluate(bad)
    _assert_same(solid_out["numpy"], solid_out["numba"])
    _assert_same(prony_out["numpy"], prony_out["numba"])
    # the linearised pressure differs from the exact one, and the history stress is not
    # zero: both terms are exercised
    assert np.abs(solid_out["numba"][3].matrix - solid_out["numba"][0].matrix).max() > 1e-6
    assert np.abs(prony._history_stress()[0]).max() > 1e-3
