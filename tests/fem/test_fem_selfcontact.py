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
