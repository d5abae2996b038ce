"""Self-contact: gap gradient, Woodbury solve of the low-rank tangent, fold measure."""

import numpy as np
import pytest
import scipy.sparse as sp

from fem.folds import fold_runs
from fem.lowrank import CoupledModel, CoupledTangent
from fem.selfcontact import gap_gradient


def test_fem_selfcontact_gap_gradient_matches_finite_differences():
    rng = np.random.default_rng(1)
    xs, x1, x2 = rng.normal(size=(3, 5, 2))
    g, xi, dg = gap_gradient(xs, x1, x2)
    eps = 1e-7
    for k in range(6):
        args = [xs.copy(), x1.copy(), x2.copy()]
        args[k // 2][:, k % 2] += eps
        gp = gap_gradient(*args)[0]
        args[k // 2][:, k % 2] -= 2 * eps
        gm = gap_gradient(*args)[0]
        np.testing.assert_allclose(dg[:, k], (gp - gm) / (2 * eps), rtol=1e-6, atol=1e-8)
    # flat segment along +x: outward normal +y, gap = height, projection parameter
    g, xi, _ = gap_gradient(np.array([[0.3, -0.1]]), np.array([[0.0, 0.0]]),
                            np.array([[1.0, 0.0]]))
    assert g[0] == pytest.approx(-0.1) and xi[0] == pytest.approx(0.3)


def test_fem_lowrank_woodbury_equals_direct_solve():
    rng = np.random.default_rng(2)
    n, p = 40, 3
    A = sp.diags([-1.0, 2.5, -1.0], [-1, 0, 1], shape=(n, n)).tocsr()
    V = sp.random(n, p, density=0.2, random_state=3, format="csc")
    k = rng.uniform(1, 10, p)
    b = rng.normal(size=n)
    model = CoupledModel.__new__(CoupledModel)
    model.solve_sparse = None

    class Lin:
        factor_time = solve_time = 0.0

        def solve(self, K, rhs):
            return sp.linalg.spsolve(K.tocsc(), rhs)

    from fem.solver import Timings
    model.linear, model.timings = Lin(), Timings()
    x = model.solve(CoupledTangent(A, V, k), b)
    full = (A + V @ sp.diags(k) @ V.T).toarray()
    np.testing.assert_allclose(full @ x, b, atol=1e-10)


def test_fem_fold_runs_half_contour_length():
    x = np.column_stack([np.arange(10) * 0.2, np.zeros(10)])
    runs = fold_runs(np.array([2, 3, 4, 5, 8]), x, gap=2)
    assert runs[0][:2] == (2, 5) and runs[0][2] == pytest.approx(0.3)
    assert runs[1][:2] == (8, 8) and runs[1][2] == 0.0
    assert fold_runs(np.array([], dtype=int), x) == []


def test_fem_selfcontact_closest_gap_is_continuous_across_a_vertex():
    """A slave sliding past the end of a segment: the gap switches from the line gap to
    the distance to the end vertex without a jump, and its gradient matches differences."""
    from fem.selfcontact import SelfContact, closest_gap

    poly = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, -0.6]])  # convex vertex at (1, 0)
    nn = SelfContact.node_normals(poly)
    xs_path = np.stack([np.linspace(0.6, 1.4, 801), np.full(801, -0.02)], 1)
    g0, xi0, _ = closest_gap(xs_path, np.repeat(poly[[0]], 801, 0),
                             np.repeat(poly[[1]], 801, 0), nn, np.zeros(801, int))
    g1, xi1, _ = closest_gap(xs_path, np.repeat(poly[[1]], 801, 0),
                             np.repeat(poly[[2]], 801, 0), nn, np.ones(801, int))
    closest = np.where(np.abs(g0) < np.abs(g1), g0, g1)
    assert np.abs(np.diff(closest)).max() < 2e-3  # steps of the path are 1e-3
    assert (xi0 > 1).any() and (xi1 < 0).any()  # both segment ends were crossed
    rng = np.random.default_rng(3)
    for xs in ([1.2, -0.05], [0.5, -0.05], [-0.3, 0.1]):
        z = np.concatenate([xs, poly[0], poly[1]]) + 0.0
        g, _, dg = closest_gap(z[None, 0:2], z[None, 2:4], z[None, 4:6], nn, np.zeros(1, int))
        d = rng.normal(size=6) * 1e-6
        gp = closest_gap((z + d)[None, 0:2], (z + d)[None, 2:4], (z + d)[None, 4:6], nn,
                         np.zeros(1, int))[0]
        gm = closest_gap((z - d)[None, 0:2], (z - d)[None, 2:4], (z - d)[None, 4:6], nn,
                         np.zeros(1, int))[0]
        assert (gp - gm)[0] / 2 == pytest.approx(dg[0] @ d, rel=1e-5, abs=1e-14)


def test_fem_fold_spans_enclosed_stretch():
    from fem.folds import fold_spans

    x = np.stack([np.arange(12.0), np.zeros(12)], 1)
    # a closed fold 3..8 (pairs 3->7 and 5->4) and a separate one 10..11
    spans = fold_spans(np.array([3, 5, 10]), np.array([7, 4, 10]), x)
    assert [(a, b) for a, b, _ in spans] == [(3, 8), (10, 11)]
    assert spans[0][2] == pytest.approx(2.5) and spans[1][2] == pytest.approx(0.5)
    # losing the inner pair keeps the fold's size: it is still enclosed by 3 -> 7
    assert fold_spans(np.array([3]), np.array([7]), x)[0][2] == pytest.approx(2.5)
    assert fold_spans(np.array([], int), np.array([], int), x) == []
