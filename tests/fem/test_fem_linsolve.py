"""Linear solvers and the precomputed sparse pattern against scipy references."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fem.core.assembly import SparsePattern
from fem.solve.linsolve import LinearSolver


def _grid_laplacian(nx: int, ny: int, shift: float) -> sp.csr_matrix:
    """5-point Laplacian on an nx x ny grid numbered row by row, minus ``shift`` I."""
    lap1 = lambda n: sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))  # noqa: E731
    A = sp.kron(sp.eye(ny), lap1(nx)) + sp.kron(lap1(ny), sp.eye(nx))
    A = (A - shift * sp.eye(nx * ny)).tocsr()
    A.sort_indices()
    return A


# SPD (Cholesky); one local negative mode (a softened node: pinned Cholesky); one
# smooth negative mode and many negative modes (banded LU)
@pytest.mark.parametrize("shift, soft", [(0.0, 0.0), (0.0, 10.0), (0.28, 0.0), (1.3, 0.0)])
@pytest.mark.parametrize("name", ["banded", "superlu"])
def test_fem_linear_solvers_match_spsolve(name, shift, soft):
    nx, ny = 30, 7
    A = _grid_laplacian(nx, ny, shift) + 0.1 * sp.eye(nx * ny)
    A = (A - soft * sp.coo_matrix(([1.0], ([100], [100])), shape=A.shape)).tocsr()
    A.sort_indices()
    n_negative = int((np.linalg.eigvalsh(A.toarray()) < 0).sum())
    assert n_negative == (0 if shift == soft == 0 else 1 if shift < 1 else 17)
    b = np.random.default_rng(0).standard_normal(nx * ny)
    solver = LinearSolver(name)
    # column-major numbering: band nx -> ny
    j, i = np.divmod(np.arange(nx * ny), nx)
    solver.setup(A.indptr, A.indices, np.lexsort((j, i)))
    x = solver.solve(A, b)
    np.testing.assert_allclose(x, spla.spsolve(A.tocsc(), b), rtol=1e-9, atol=1e-12)
    X = solver.solve(A, np.column_stack([b, -2 * b]))  # several right-hand sides
    np.testing.assert_allclose(X, np.column_stack([x, -2 * x]), rtol=1e-9, atol=1e-12)
    if name == "banded":
        assert solver._band["w"] == ny
        # a pin removes at most one negative eigenvalue; a smooth mode needs more pins
        # than max_pins (the LU fallback)
        assert solver.pinned == (2 if soft else 0)
        assert solver.indefinite == (2 if shift > 0 else 0)
        # asked for a definite matrix only: the Cholesky's answer, or None (no pin, no LU)
        y = solver.solve(A, b, require="definite")
        assert (y is None) is (n_negative > 0)
        if y is not None:
            np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-14)
        assert solver.pinned == (2 if soft else 0) and solver.indefinite == (2 if shift else 0)
        z = solver.solve(A, b, require="pinned")  # pinned Cholesky or None, never LU
        assert (z is None) is (shift > 0) and solver.indefinite == (2 if shift else 0)
        if z is not None:
            np.testing.assert_allclose(z, x, rtol=1e-9, atol=1e-12)


def test_fem_sparse_pattern_matches_coo_assembly():
    rng = np.random.default_rng(2)
    n = 40
    free = np.ones(n, dtype=bool)
    free[[0, 7, 39]] = False
    blocks = [(rng.integers(0, n, 300), rng.integers(0, n, 300)) for _ in range(2)]
    pattern = SparsePattern(n, free, blocks)
    values = [rng.standard_normal(300) for _ in range(2)]
    K = pattern.matrix(values)
    rows_of = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
    assert np.all(K.indices[pattern.diagonal] == rows_of[pattern.diagonal])
    K = K.toarray()
    rows = np.concatenate([r for r, _ in blocks])
    cols = np.concatenate([c for _, c in blocks])
    full = sp.coo_matrix((np.concatenate(values), (rows, cols)), shape=(n, n)).toarray()
    np.testing.assert_allclose(K, full[np.ix_(free, free)], atol=1e-14)


def _column_major(nx: int, ny: int) -> np.ndarray:
    j, i = np.divmod(np.arange(nx * ny), nx)
    return np.lexsort((j, i))


@pytest.mark.parametrize("method", ["block", "lu"])
def test_fem_banded_indefinite_block_ldl_matches_spsolve(method):
    # 17 negative eigenvalues: the pin cannot help; the block L D L^T (LU blocks where a
    # Schur complement is indefinite) or banded LU solves it exactly
    nx, ny = 30, 7
    A = _grid_laplacian(nx, ny, 1.3) + 0.1 * sp.eye(nx * ny)
    A = A.tocsr()
    A.sort_indices()
    rng = np.random.default_rng(1)
    B = rng.standard_normal((nx * ny, 3))
    solver = LinearSolver("banded")
    solver.indefinite_method = method
    solver.setup(A.indptr, A.indices, _column_major(nx, ny))
    for _ in range(2):  # the second goes to the block factorisation straight away
        X = solver.solve(A, B)
        np.testing.assert_allclose(A @ X, B, rtol=0, atol=1e-10 * np.abs(B).max())
        np.testing.assert_allclose(X, spla.spsolve(A.tocsc(), B), rtol=1e-9, atol=1e-12)
    assert solver.indefinite == 2 and solver.pinned == 0
    assert solver.lu == (2 if method == "lu" else 0)
    # back to a positive definite matrix: block Cholesky throughout, then plain Cholesky
    P = (_grid_laplacian(nx, ny, 0.0) + 0.1 * sp.eye(nx * ny)).tocsr()
    P.sort_indices()
    for _ in range(2):
        x = solver.solve(P, B[:, 0])
        np.testing.assert_allclose(x, spla.spsolve(P.tocsc(), B[:, 0]), rtol=1e-10)
    assert solver.indefinite == 2 and solver.lu == (2 if method == "lu" else 0)
    assert solver.solve(A, B[:, 0], require="definite") is None


def test_fem_banded_block_ldl_falls_back_to_lu_on_a_singular_block():
    # a leading diagonal block made exactly singular (its smallest eigenvalue removed):
    # the block factorisation, which does not pivot across blocks, cannot factor it; the
    # banded LU can
    nx, ny = 30, 7
    order = _column_major(nx, ny)
    A = (_grid_laplacian(nx, ny, 1.3) + 0.1 * sp.eye(nx * ny)).toarray()
    first = order[:ny]  # the unknowns of the first block in the band ordering
    lam, vec = np.linalg.eigh(A[np.ix_(first, first)])
    A[np.ix_(first, first)] -= lam[0] * np.outer(vec[:, 0], vec[:, 0])
    assert abs(np.linalg.det(A[np.ix_(first, first)])) < 1e-12
    A = sp.csr_matrix(A)
    A.sort_indices()
    b = np.random.default_rng(2).standard_normal(nx * ny)
    solver = LinearSolver("banded")
    solver.setup(A.indptr, A.indices, order)
    x = solver.solve(A, b)
    assert solver.lu == 1 and solver.indefinite == 1
    np.testing.assert_allclose(x, np.linalg.solve(A.toarray(), b), rtol=1e-8, atol=1e-10)


# every banded path keeps its factorisation: SPD (Cholesky), one local negative mode
# (pinned Cholesky), many negative modes (block L D L^T, or banded LU)
@pytest.mark.parametrize("shift, soft, method, path", [
    (0.0, 0.0, "block", "cholesky"), (0.0, 10.0, "block", "pinned"),
    (1.3, 0.0, "block", "block"), (1.3, 0.0, "lu", "lu")])
def test_fem_banded_resolve_and_capacitance_match_dense(shift, soft, method, path):
    nx, ny = 30, 7
    A = _grid_laplacian(nx, ny, shift) + 0.1 * sp.eye(nx * ny)
    A = (A - soft * sp.coo_matrix(([1.0], ([100], [100])), shape=A.shape)).tocsr()
    A.sort_indices()
    rng = np.random.default_rng(4)
    # columns supported on a few unknowns in the right half of the band (as the DOFs of
    # a fold's self-contact pairs): the forward substitutions start there
    V = np.zeros((nx * ny, 5))
    for j in range(5):
        V[rng.choice(np.arange(150, 190), 6, replace=False), j] = rng.standard_normal(6)
    b = rng.standard_normal(nx * ny)
    solver = LinearSolver("banded")
    solver.indefinite_method = method
    solver.setup(A.indptr, A.indices, _column_major(nx, ny))
    assert solver.resolve(b) is None and solver.capacitance(V) is None  # nothing factored
    x = solver.solve(A, b)
    taken = ("lu" if solver.lu else "block" if solver.indefinite else "pinned"
             if solver.pinned else "cholesky")
    assert taken == path
    Ad = A.toarray()
    np.testing.assert_allclose(solver.resolve(-3 * b), -3 * x, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(solver.resolve(V), np.linalg.solve(Ad, V), rtol=1e-9,
                               atol=1e-11)
    C = solver.capacitance(V)
    if path in ("cholesky", "block"):  # forward substitutions only
        np.testing.assert_allclose(C, V.T @ np.linalg.solve(Ad, V), rtol=1e-9, atol=1e-11)
    else:  # no capacitance from a pinned or an LU factorisation
        assert C is None
    # with the next matrix going straight to the block L D L^T, 5 columns (< 16) take the
    # (1 + p)-column solve; 16 and more, or any other path, the capacitance
    assert solver.capacitance_pays(5) is (not (path == "block"))
    assert solver.capacitance_pays(16)


@pytest.mark.parametrize("shift", [0.0, 1.3])
def test_fem_coupled_woodbury_solve_matches_the_assembled_matrix(shift):
    from fem.solve.lowrank import CoupledModel, CoupledTangent
    from fem.solve.solver import Timings

    nx, ny = 30, 7
    A = (_grid_laplacian(nx, ny, shift) + 0.1 * sp.eye(nx * ny)).tocsr()
    A.sort_indices()
    rng = np.random.default_rng(5)
    p = 4
    rows = rng.choice(np.arange(120, 200), (p, 6))
    V = sp.csc_matrix((rng.standard_normal(p * 6), (rows.ravel(), np.repeat(np.arange(p), 6))),
                      shape=(nx * ny, p))
    k = rng.uniform(1.0, 5.0, p)
    b = rng.standard_normal(nx * ny)
    reference = np.linalg.solve((A + V @ sp.diags(k) @ V.T).toarray(), b)
    for name in ("banded", "superlu"):
        model = CoupledModel.__new__(CoupledModel)  # only its linear algebra
        model.linear, model.timings = LinearSolver(name), Timings()
        model.linear.setup(A.indptr, A.indices, _column_major(nx, ny))
        x = model.solve(CoupledTangent(A, V, k), b)
        np.testing.assert_allclose(x, reference, rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("soft", [0.0, 10.0])
def test_fem_banded_cholesky_in_place_keeps_the_matrix_and_the_factor(soft):
    """The band is factored in place (Fortran order, no copy): the CSR values stay as
    they were, a pinned tangent is rebuilt for its second factorisation, and the kept
    factor solves further right-hand sides as the dense solve does."""
    nx, ny = 30, 7
    A = _grid_laplacian(nx, ny, 0.0) + 0.1 * sp.eye(nx * ny)
    A = (A - soft * sp.coo_matrix(([1.0], ([100], [100])), shape=A.shape)).tocsr()
    A.sort_indices()
    data = A.data.copy()
    rng = np.random.default_rng(3)
    b, c = rng.standard_normal((2, nx * ny))
    solver = LinearSolver("banded")
    solver.setup(A.indptr, A.indices, _column_major(nx, ny))
    dense = A.toarray()
    for _ in range(2):
        x = solver.solve(A, b)
        np.testing.assert_allclose(dense @ x, b, rtol=0, atol=1e-10 * np.abs(b).max())
        np.testing.assert_array_equal(A.data, data)
        y = solver.resolve(c)
        np.testing.assert_allclose(y, np.linalg.solve(dense, c), rtol=1e-9, atol=1e-12)
    assert solver.pinned == (2 if soft else 0)
