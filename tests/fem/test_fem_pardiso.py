"""The PARDISO back end (symmetric indefinite, analysed once per pattern) against dense
algebra, the banded solver and a scene run; and the solver factory.

Skipped where pypardiso (the extra ``afmconfocal[pardiso]``) is not installed, except the
factory tests, which need no PARDISO.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from fem.solve.backends import available_solvers, solver_factory
from fem.solve.linsolve import LinearSolver

needs_pardiso = pytest.mark.skipif("pardiso" not in available_solvers(),
                                   reason="pypardiso (extra afmconfocal[pardiso]) not installed")


def _grid(nx: int, ny: int, shift: float, soft: float = 0.0) -> sp.csr_matrix:
    """5-point Laplacian + 0.1 I on an nx x ny grid, minus ``shift`` I, with node 100's
    diagonal lowered by ``soft`` (the banded solver tests' matrices)."""
    lap1 = lambda n: sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))  # noqa: E731
    A = sp.kron(sp.eye(ny), lap1(nx)) + sp.kron(lap1(ny), sp.eye(nx))
    A = A + (0.1 - shift) * sp.eye(nx * ny)
    A = (A - soft * sp.coo_matrix(([1.0], ([100], [100])), shape=A.shape)).tocsr()
    A.sort_indices()
    return A


def _column_major(nx, ny):
    j, i = np.divmod(np.arange(nx * ny), nx)
    return np.lexsort((j, i))


@needs_pardiso
@pytest.mark.parametrize("name", ["pardiso", "banded+pardiso"])
@pytest.mark.parametrize("shift, soft", [(0.0, 0.0), (0.0, 10.0), (0.28, 0.0), (1.3, 0.0)])
def test_fem_pardiso_matches_dense_and_banded(name, shift, soft):
    nx, ny = 30, 7
    A = _grid(nx, ny, shift, soft)
    dense = A.toarray()
    n_negative = int((np.linalg.eigvalsh(dense) < 0).sum())
    assert n_negative == (0 if shift == soft == 0 else 1 if shift < 1 else 17)
    b = np.random.default_rng(0).standard_normal(nx * ny)
    reference = np.linalg.solve(dense, b)
    solver = solver_factory(name)(A.indptr, A.indices, _column_major(nx, ny))
    assert solver.name == name
    x = solver.solve(A, b)
    np.testing.assert_allclose(x, reference, rtol=1e-9, atol=1e-12)
    if name == "pardiso" or n_negative:
        assert solver.negative == n_negative  # inertia from the L D L^T
    # banded+pardiso: a definite matrix by the banded Cholesky, else by PARDISO
    assert solver.cholesky == (name != "pardiso" and n_negative == 0)
    assert solver.fallbacks == 0
    banded = LinearSolver("banded")
    banded.setup(A.indptr, A.indices, _column_major(nx, ny))
    np.testing.assert_allclose(x, banded.solve(A, b), rtol=1e-9, atol=1e-12)
    X = solver.solve(A, np.column_stack([b, -2 * b]))  # several right-hand sides
    np.testing.assert_allclose(X, np.column_stack([x, -2 * x]), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(solver.resolve(3 * b), 3 * x, rtol=1e-9, atol=1e-12)
    # "definite": None unless positive definite; "pinned": None beyond one negative mode
    y = solver.solve(A, b, require="definite")
    assert (y is None) is (n_negative > 0)
    z = solver.solve(A, b, require="pinned")
    assert (z is None) is (n_negative > 1)
    for v in (y, z):
        if v is not None:
            np.testing.assert_allclose(v, reference, rtol=1e-9, atol=1e-12)
    if name == "pardiso":
        assert solver.analysis_time > 0 and solver.factorisations == 4


@needs_pardiso
def test_fem_pardiso_new_values_reuse_the_analysis():
    """Numeric refactorisation only: other values on the same pattern (an indefinite
    matrix after a definite one, and back) solve exactly without a new analysis."""
    nx, ny = 24, 6
    mats = [_grid(nx, ny, s) for s in (0.0, 1.3, 0.5, 0.0)]
    solver = solver_factory("pardiso")(mats[0].indptr, mats[0].indices)
    b = np.linspace(-1.0, 2.0, nx * ny)
    solver.solve(mats[0], b)
    t_analysis = solver.analysis_time
    for A in mats:
        np.testing.assert_allclose(solver.solve(A, b), np.linalg.solve(A.toarray(), b),
                                   rtol=1e-9, atol=1e-12)
    assert solver.analysis_time == t_analysis
    with pytest.raises(ValueError, match="stored entries"):
        solver.solve(sp.eye(nx * ny, format="csr"), b)  # another pattern


@needs_pardiso
def test_fem_pardiso_missing_diagonal_entries():
    """A pattern without some diagonal entries (PARDISO needs them: stored as zeros)."""
    A = sp.csr_matrix(np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 2.0], [0.0, 2.0, 3.0]]))
    A.sort_indices()
    solver = solver_factory("pardiso")(A.indptr, A.indices)
    b = np.array([1.0, -2.0, 0.5])
    np.testing.assert_allclose(solver.solve(A, b), np.linalg.solve(A.toarray(), b),
                               rtol=1e-12)


@needs_pardiso
def test_fem_pardiso_falls_back_to_the_banded_solver():
    """A solve whose residual fails the check goes to the banded solver (forced here by a
    zero tolerance on an indefinite matrix), with the same answer."""
    nx, ny = 30, 7
    A = _grid(nx, ny, 1.3)
    b = np.random.default_rng(1).standard_normal(nx * ny)
    solver = solver_factory("pardiso")(A.indptr, A.indices, _column_major(nx, ny))
    solver.residual_tol = 0.0
    x = solver.solve(A, b)
    assert solver.fallbacks == 1
    np.testing.assert_allclose(x, np.linalg.solve(A.toarray(), b), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(solver.resolve(b), x, rtol=1e-12)  # the fallback's factor


@needs_pardiso
def test_fem_banded_pardiso_switches_back_and_forth():
    """``banded+pardiso``: the Cholesky for a definite matrix; an indefinite one goes to
    PARDISO, and so does the next one (without a Cholesky attempt) until one is definite
    again; every answer exact."""
    nx, ny = 30, 7
    A, B = _grid(nx, ny, 0.0), _grid(nx, ny, 1.3)
    b = np.random.default_rng(2).standard_normal(nx * ny)
    solver = solver_factory("banded+pardiso")(A.indptr, A.indices, _column_major(nx, ny))
    band = solver._fallback
    counts = []
    for M in (A, B, B, A, A):
        np.testing.assert_allclose(solver.solve(M, b), np.linalg.solve(M.toarray(), b),
                                   rtol=1e-9, atol=1e-12)
        counts.append((solver.cholesky, solver.factorisations))
    # A: Cholesky; B: Cholesky fails, PARDISO; B: PARDISO only; A: PARDISO (finds it
    # definite); A: Cholesky again
    assert counts == [(1, 0), (1, 1), (1, 2), (1, 3), (2, 3)]
    assert band.pinned == band.indefinite == band.lu == 0  # no banded indefinite path
    assert solver.solve(B, b, require="definite") is None


@needs_pardiso
@pytest.mark.parametrize("name", ["pardiso", "banded+pardiso"])
@pytest.mark.parametrize("shift", [0.0, 1.3])
def test_fem_pardiso_woodbury_self_contact_solve(name, shift):
    """The self-contact pairs' low-rank terms by the Woodbury identity on PARDISO's
    factorisation, against the assembled matrix."""
    from fem.solve.lowrank import CoupledModel, CoupledTangent
    from fem.solve.solver import Timings

    nx, ny = 30, 7
    A = _grid(nx, ny, shift)
    rng = np.random.default_rng(5)
    p = 4
    rows = rng.choice(np.arange(120, 200), (p, 6))
    V = sp.csc_matrix((rng.standard_normal(p * 6), (rows.ravel(), np.repeat(np.arange(p), 6))),
                      shape=(nx * ny, p))
    k = rng.uniform(1.0, 5.0, p)
    b = rng.standard_normal(nx * ny)
    reference = np.linalg.solve((A + V @ sp.diags(k) @ V.T).toarray(), b)
    model = CoupledModel.__new__(CoupledModel)  # only its linear algebra
    model.linear = solver_factory(name)(A.indptr, A.indices, _column_major(nx, ny))
    model.timings = Timings()
    for _ in range(2):  # the second time the indefinite matrix goes straight to PARDISO
        x = model.solve(CoupledTangent(A, V, k), b)
        np.testing.assert_allclose(x, reference, rtol=1e-9, atol=1e-11)


def test_fem_solver_factory_picks_and_rejects():
    nx, ny = 30, 7
    A = _grid(nx, ny, 0.0)
    s = solver_factory("banded")(A.indptr, A.indices, _column_major(nx, ny))
    assert isinstance(s, LinearSolver) and s.name == "banded" and s._band["w"] == ny
    assert solver_factory("superlu")(A.indptr, A.indices).name == "superlu"
    auto = solver_factory("auto")(A.indptr, A.indices, _column_major(nx, ny))
    assert auto.name == ("banded+pardiso" if "pardiso" in available_solvers() else "banded")
    with pytest.raises(ValueError, match="unknown linear solver 'mumps'"):
        solver_factory("mumps")
    if "pardiso" not in available_solvers():
        with pytest.raises(ImportError, match="pypardiso"):
            solver_factory("pardiso")


def test_fem_solver_options_name_the_bad_key():
    from fem.solve.solver import SolverOptions

    with pytest.raises(ValueError, match=r"\[solver\] linear_solver must be one of"):
        SolverOptions(linear_solver="mumps")
    with pytest.raises(ValueError, match=r"\[solver\] linear_threads must be >= 1"):
        SolverOptions(linear_threads=0)


def test_fem_model_takes_a_factory():
    """A callable is the factory as it is: the model solves with what it returns (Newton
    on the relaxation tests' double well converges to its saddle at 0)."""
    from test_fem_relax import DoubleWell

    from fem.solve.solver import Model, SolverOptions, newton

    made = []

    def factory(indptr, indices, ordering=None):
        s = LinearSolver("superlu")
        s.setup(indptr, indices, ordering)
        made.append(s)
        return s

    model = Model([DoubleWell()], 2, np.array([], dtype=int), linear_solver=factory)
    assert len(made) == 1 and model.linear is made[0]
    res = newton(model, np.array([0.1, 0.1]),
                 SolverOptions(rtol=1e-8, force_floor=1e-10, max_iterations=30))
    assert res.success and np.allclose(res.u, 0.0, atol=1e-8)
    assert made[0].factor_time > 0  # it did the solves


@needs_pardiso
def test_fem_pardiso_scene_forces_match_the_banded_solver():
    """A short run of the coarse folding scene (indentation, hold and the start of the
    slide, with cohesion and self-contact) gives the banded solver's forces."""
    from test_fem_folds import coarse

    runs = {}
    for name in ("banded", "pardiso", "banded+pardiso"):
        b, s, h = coarse(8e3, 16e-6, 2e-6, solver={"linear_solver": name})
        assert b.model.linear.name == name
        runs[name] = h
    hb = runs["banded"]
    scale = np.abs(hb[:, 3:5]).max()  # F_normal_N, F_lateral_N
    for name in ("pardiso", "banded+pardiso"):
        assert runs[name].shape == hb.shape
        np.testing.assert_allclose(runs[name][:, 3:5], hb[:, 3:5], rtol=0, atol=1e-8 * scale)


@needs_pardiso
def test_fem_pardiso_hard_cases_near_singular_and_cutback_storm():
    """Hard cases with PARDISO: bulk/shear 1e4 (a near-singular tangent) and a first
    increment far too large (a storm of cut-backs): no NaN, and the banded solver's
    frictionless indentation force within 1e-6."""
    from test_fem_robust import R, final_state, scene

    from fem.problem.scene import build
    from fem.solve.solver import run

    for kwargs, extra in (({"bulk_ratio": 1e4}, {}),
                          ({}, {"initial_increment": 3.4, "max_increment": 3.4,
                                "max_iterations": 6})):
        forces = {}
        for name in ("banded", "pardiso", "banded+pardiso"):
            built = build(scene(0.4 * R, 1.0e-6, linear_solver=name, **kwargs, **extra))
            result = run(built.model, built.path, built.options)
            final_state(built, result)  # success, finite, J > 0
            assert built.model.linear.name == name
            if extra:
                assert result.cutbacks >= 1
            forces[name] = built.probe.line_force(result.u)[1]
        assert forces["pardiso"] == pytest.approx(forces["banded"], rel=1e-6)
        assert forces["banded+pardiso"] == pytest.approx(forces["banded"], rel=1e-6)


@needs_pardiso
def test_fem_pardiso_stops_cleanly(tmp_path):
    """A run that cannot go on stops with a clear status and the last converged state;
    the summary names the back end and its thread count."""
    from test_fem_robust import R, scene

    from fem.post.output import Recorder, write_outputs
    from fem.problem.scene import build
    from fem.solve.solver import run

    built = build(scene(0.4 * R, 1.0e-6, initial_increment=0.5, max_increment=0.5,
                        min_increment=0.3, max_iterations=1, linear_solver="pardiso"))
    rec = Recorder(built)
    result = run(built.model, built.path, built.options, on_converged=rec)
    assert not result.success and "minimum" in result.message
    assert np.all(np.isfinite(result.u))
    summary = write_outputs(tmp_path, built, result, rec)
    assert summary["linear_solver"] == "pardiso" and summary["linear_solver_threads"] == 1


@needs_pardiso
def test_fem_pardiso_fold_snap_same_outcome(name="banded+pardiso"):
    """Through a fold snap (the coarse strong-interface scene): the banded solver's
    outcome, a fold at the leading edge before the peak, with no NaN."""
    from test_fem_folds import R as R_folds
    from test_fem_folds import coarse

    b, s, h = coarse(8e3, 16e-6, 13e-6, solver={"linear_solver": name})
    assert b.model.linear.name == name and np.all(np.isfinite(h))
    assert s["fold_detected"]
    nuc = next(e for e in s["fold_events"] if e["event"] == "nucleation")
    assert nuc["fold_x_m"] > nuc["x_m"] + 0.5 * R_folds
    assert s["fold_before_peak"] and s["fold_size_at_peak_m"] > 0
    assert b.model.linear.indefinite > 0  # it did factor indefinite tangents
