"""Hard cases with every speed lever on (issue 23): the compiled kernel (where numba is
installed), the extrapolating predictor and the error-based increment control, through a
fold snap, a near-singular tangent, a cut-back storm and a run that cannot go on."""

import numpy as np
import pytest
from test_fem_folds import R as R_folds
from test_fem_folds import coarse
from test_fem_robust import R, final_state, scene

from fem.post.output import Recorder, write_outputs
from fem.problem.scene import build
from fem.solve.solver import run

#: The fastest settings of the solver (the kernel is chosen by what is installed)
FASTEST = {"predictor": "extrapolate", "step_control": "error"}


def _kernel_expected() -> str:
    try:
        import numba  # noqa: F401
    except ImportError:
        return "numpy"
    return "numba"


def _cohesive(sc, sigma=5e3):
    """``sc`` with a bonded cohesive interface of stiffness 2e11 N/m³."""
    return sc.updated({"interface": {"sigma_max": sigma, "delta_f": 2e-6, "stiffness": 2e11,
                                     "tangent": "implex"}})


def test_fem_fastest_through_a_fold_snap():
    """The coarse strong-interface scene (its fold nucleates at the leading edge and snaps
    open before the peak): the same outcome as with the default settings, no NaN
    (``coarse`` asserts success, finite displacements and J > 0)."""
    b, s, h = coarse(8e3, 16e-6, 13e-6, solver=FASTEST)
    assert b.solid.kernel == _kernel_expected()
    assert b.options.step_control == "error" and b.options.predictor == "extrapolate"
    assert np.all(np.isfinite(h))
    assert s["fold_detected"] and s["fold_size_max_m"] >= s["fold_threshold_m"]
    nuc = next(e for e in s["fold_events"] if e["event"] == "nucleation")
    assert nuc["fold_x_m"] > nuc["x_m"] + 0.5 * R_folds  # ahead of the probe
    assert s["fold_before_peak"] and s["fold_size_at_peak_m"] > 0


@pytest.mark.parametrize("case, tol", [("near-singular", 1e-6),
                                       ("near-singular, bonded", 1e-3), ("storm", 1e-6)])
def test_fem_fastest_hard_tangents_give_the_default_forces(case, tol):
    """Bulk/shear 1e4 (a near-singular tangent), the same with a bonded 2e11 N/m³
    interface, and a first increment far too large (a storm of cut-backs): no NaN, J > 0,
    and the normal force of the default settings within ``tol``. Frictionless, the
    equilibrium does not depend on the increments (1e-6); bonded, a node bonds at the
    increment it touches, so other increments give another bonded set (measured 2.2e-4)."""
    kw = {"bulk_ratio": 1e4} if case.startswith("near-singular") else {}
    storm = ({"initial_increment": 3.4, "max_increment": 3.4, "max_iterations": 6}
             if case == "storm" else {})
    forces = {}
    for name, solver in (("default", {}), ("fastest", FASTEST)):
        sc = scene(0.4 * R, 1.0e-6, rtol=1e-9, **kw, **storm, **solver)
        built = build(_cohesive(sc) if "bonded" in case else sc)
        result = run(built.model, built.path, built.options)
        final_state(built, result)  # success, finite, J > 0
        if storm:
            assert result.cutbacks >= 1
        forces[name] = built.probe.line_force(result.u)[1]
    assert forces["fastest"] > 0
    assert forces["fastest"] == pytest.approx(forces["default"], rel=tol)


def test_fem_fastest_stops_cleanly(tmp_path):
    """A run that cannot go on (one Newton iteration allowed, increments at their minimum)
    stops with a clear status and the last converged state, also with the fastest settings."""
    built = build(_cohesive(scene(0.4 * R, 1.0e-6, initial_increment=0.5, max_increment=0.5,
                                  min_increment=0.3, max_iterations=1, **FASTEST)))
    rec = Recorder(built)
    result = run(built.model, built.path, built.options, on_converged=rec)
    assert not result.success and "minimum" in result.message
    assert np.all(np.isfinite(result.u))
    summary = write_outputs(tmp_path, built, result, rec)
    assert summary["success"] is False and summary["kernel"] == _kernel_expected()


def test_fem_step_control_name_is_checked():
    from fem.problem.spec import SceneError

    with pytest.raises(SceneError, match="step_control"):
        build(scene(0.4 * R, 1.0e-6, step_control="adaptive"))


def test_fem_error_step_control_sizes_increments_from_the_implex_lag():
    """``step_control = "error"`` on a bonded slide with a tight implex tolerance: after
    each converged increment whose damage lag is ``rho`` of the tolerance, the next is at
    most ``max(0.5, 0.8 / rho)`` times as long; with ``"iterations"`` increments grow
    past that (so the rule is what makes the difference), and the forces stay within
    the implex tolerance's effect (2 %) of each other (measured: 16 increments with
    ``rho > 0.6``, none followed by a longer one than the rule allows; 11 such with
    ``"iterations"``; lateral forces within 1e-4)."""
    out = {}
    for ctl in ("iterations", "error"):
        sc = _cohesive(scene(0.4 * R, 1.0e-6, slide=3e-6, max_increment=0.2,
                             step_control=ctl), sigma=1.5e3)
        sc = sc.updated({"interface": {"implex_tolerance": 0.02}})
        built = build(sc)
        steps = []

        def on_converged(t, u, it, built=built, steps=steps):
            steps.append((t, built.model.step_error(), built.probe.line_force(u)[0]))

        result = run(built.model, built.path, built.options, on_converged=on_converged)
        assert result.success, result.message
        t, rho, fl = (np.array(v) for v in zip(*steps, strict=True))
        dt = np.diff(t)
        grow = dt[1:] / dt[:-1]
        limit = np.maximum(0.5, 0.8 / np.maximum(rho[1:-1], 1e-300))
        lagging = rho[1:-1] > 0.6
        # (1 %: a step stretched onto a path breakpoint, by at most 0.1 %)
        out[ctl] = (np.sum(lagging), np.any(grow[lagging] > limit[lagging] * 1.01),
                    fl[-1])
    assert out["error"][0] >= 3  # the rule was exercised
    assert not out["error"][1]
    assert out["iterations"][1]
    assert out["error"][2] == pytest.approx(out["iterations"][2], rel=0.02)
