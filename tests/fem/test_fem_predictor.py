"""The extrapolating increment predictor (``[solver] predictor = "extrapolate"``): the same
converged states as the tangent predictor, without its factorisation."""

import numpy as np
import pytest
from test_fem_robust import R, final_state, scene

from fem.problem.scene import build
from fem.solve.solver import SolverOptions, run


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
