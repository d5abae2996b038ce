"""The extrapolating increment predictor (``[solver] predictor = "extrapolate"``): the same
converged states as the tangent predictor, without its factorisation."""

import numpy as np
import pytest
from test_fem_robust import R, final_state, scene

from fem.scene import build
from fem.solver import SolverOptions, run


def test_fem_extrapolated_predictor_gives_the_tangent_predictors_forces():
    """Frictionless indentation and a short slide: the end state is the same equilibrium
    (forces within the Newton tolerance), whichever predictor starts the increments."""
    forces, counts = {}, {}
    for predictor in ("tangent", "extrapolate", "none"):
        built = build(scene(0.4 * R, 2.0e-6, slide=2e-6, predictor=predictor, rtol=1e-8))
        result = run(built.model, built.path, built.options)
        final_state(built, result)
        forces[predictor] = built.probe.line_force(result.u)
        counts[predictor] = result.newton_iterations
    for predictor in ("extrapolate", "none"):
        np.testing.assert_allclose(forces[predictor], forces["tangent"], rtol=1e-6,
                                   atol=1e-6 * abs(forces["tangent"][1]))
    # extrapolating along the slide beats no predictor at all
    assert counts["extrapolate"] < counts["none"]


def test_fem_predictor_name_is_checked():
    with pytest.raises(ValueError, match=r"\[solver\] predictor must be"):
        SolverOptions(predictor="linear")


def test_fem_modified_newton_same_forces_fewer_factorisations():
    """``reuse_below``: steps with the last factorisation while they contract end the
    frictionless indentation and slide at the plain Newton forces, with fewer
    factorisations."""
    forces, factorisations = {}, {}
    for reuse in (0.0, 0.5):
        built = build(scene(0.4 * R, 2.0e-6, slide=2e-6, reuse_below=reuse, rtol=1e-8))
        calls = []
        solve = built.model.linear.solve

        def counted(K, b, require="any", solve=solve, calls=calls):
            calls.append(1)
            return solve(K, b, require)

        built.model.linear.solve = counted
        result = run(built.model, built.path, built.options)
        final_state(built, result)
        forces[reuse] = built.probe.line_force(result.u)
        factorisations[reuse] = len(calls)
    np.testing.assert_allclose(forces[0.5], forces[0.0], rtol=1e-6,
                               atol=1e-6 * abs(forces[0.0][1]))
    assert factorisations[0.5] < factorisations[0.0]


def test_fem_coupled_resolve_keeps_the_low_rank_terms():
    """``CoupledModel.resolve`` solves with the last factorisation *and* the last
    self-contact terms (Woodbury), against the assembled matrix."""
    import scipy.sparse as sp
    from test_fem_linsolve import _column_major, _grid_laplacian

    from fem.linsolve import LinearSolver
    from fem.lowrank import CoupledModel, CoupledTangent
    from fem.solver import Timings

    nx, ny = 30, 7
    A = (_grid_laplacian(nx, ny, 0.0) + 0.1 * sp.eye(nx * ny)).tocsr()
    A.sort_indices()
    rng = np.random.default_rng(7)
    rows = rng.choice(np.arange(120, 200), (3, 6))
    V = sp.csc_matrix((rng.standard_normal(18), (rows.ravel(), np.repeat(np.arange(3), 6))),
                      shape=(nx * ny, 3))
    k = rng.uniform(1.0, 5.0, 3)
    full = (A + V @ sp.diags(k) @ V.T).toarray()
    model = CoupledModel.__new__(CoupledModel)
    model.linear, model.timings = LinearSolver("banded"), Timings()
    model.linear.setup(A.indptr, A.indices, _column_major(nx, ny))
    b1, b2 = rng.standard_normal(nx * ny), rng.standard_normal(nx * ny)
    model.solve(CoupledTangent(A, V, k), b1)
    np.testing.assert_allclose(model.resolve(b2), np.linalg.solve(full, b2), rtol=1e-9,
                               atol=1e-11)
