"""The pseudo-transient relaxation (``fem.solve.solver.relax``): a descent that walks through
negative curvature where Newton stops at a saddle or diverges."""

import numpy as np
import pytest

from fem.core.items import Evaluation, Item
from fem.solve.solver import Model, SolverOptions, newton, relax


class DoubleWell(Item):
    """Two DOFs: ``a (u0^2 - 1)^2 / 4 + b (u1^2 - 1)^2 / 4 + k (u1 - u0)^2 / 2``. With
    ``b = 0`` minima at u0 = u1 = +-1 (m) and a saddle at 0 (energy a/4 above them);
    with ``b = a`` and a weak ``k`` the tangent at 0 has two negative eigenvalues."""

    def __init__(self, a=1.0, k=50.0, b=0.0):
        self.a, self.k, self.b = a, k, b

    def pattern(self):
        return np.array([0, 0, 1, 1]), np.array([0, 1, 0, 1])

    def update(self, time):
        pass

    def admissible(self, u):
        return True

    def commit(self, u):
        pass

    def revert(self):
        pass

    def evaluate(self, u, matrix=True):
        a, k, b = self.a, self.k, self.b
        x, y = u
        e = a * (x * x - 1) ** 2 / 4 + b * (y * y - 1) ** 2 / 4 + k * (y - x) ** 2 / 2
        r = np.array([a * (x**3 - x) - k * (y - x), b * (y**3 - y) + k * (y - x)])
        K = (np.array([a * (3 * x * x - 1) + k, -k, -k, b * (3 * y * y - 1) + k])
             if matrix else None)
        return Evaluation(float(e), r, K)


@pytest.mark.parametrize("solver", ["banded", "superlu"])
def test_fem_relax_leaves_the_saddle_that_newton_converges_to(solver):
    """From u = (0.1, 0.1) Newton converges to the saddle at 0 (its first step lands on
    it); the relaxation goes downhill to the minimum at +1 (the energy and the residual
    at the end are checked against the exact minimum)."""
    opts = SolverOptions(rtol=1e-8, force_floor=1e-10, max_iterations=30)
    model = Model([DoubleWell()], 2, np.array([], dtype=int), linear_solver=solver)
    u0 = np.array([0.1, 0.1])
    res_n = newton(model, u0, opts)
    assert res_n.success and np.allclose(res_n.u, 0.0, atol=1e-8)  # the saddle
    res_r = relax(model, u0, opts)
    assert res_r.success, res_r.message
    assert res_r.u == pytest.approx([1.0, 1.0], abs=1e-8)
    energy, r, _ = model.evaluate(res_r.u, matrix=False)
    assert energy == pytest.approx(0.0, abs=1e-14) and np.abs(r).max() < 1e-10
    assert res_r.iterations < 30


def test_fem_relax_gives_newtons_answer_where_newton_works():
    """Near a minimum the shift vanishes: the same converged state as Newton."""
    opts = SolverOptions(rtol=1e-8, force_floor=1e-10)
    model = Model([DoubleWell()], 2, np.array([], dtype=int), linear_solver="banded")
    u0 = np.array([0.8, 0.9])
    res_n, res_r = newton(model, u0, opts), relax(model, u0, opts)
    assert res_n.success and res_r.success
    assert res_r.u == pytest.approx(res_n.u, abs=1e-9)
    assert res_r.u == pytest.approx([1.0, 1.0], abs=1e-9)
    assert res_r.iterations <= res_n.iterations + 3


def test_fem_newton_with_shifted_indefinite_steps_goes_downhill():
    """``indefinite = "shift"``: where the tangent has more negative modes than the pinned
    Cholesky removes (two here), Newton takes a Levenberg step (tangent + s |diag|, s
    raised until a Cholesky succeeds) instead of the LU step, so from the same start it
    reaches a minimum, not the saddle; the shift that worked is remembered."""
    well = DoubleWell(k=0.1, b=1.0)
    model = Model([well], 2, np.array([], dtype=int), linear_solver="banded")
    assert (np.linalg.eigvalsh(model.evaluate(np.array([0.1, 0.12]))[2].toarray()) < 0).all()
    lu = newton(model, np.array([0.1, 0.12]),
                SolverOptions(rtol=1e-8, force_floor=1e-10, max_iterations=30))
    assert lu.success and np.abs(lu.u).max() < 1e-8  # LU steps: to the saddle
    opts = SolverOptions(rtol=1e-8, force_floor=1e-10, max_iterations=30,
                         indefinite="shift")
    res = newton(model, np.array([0.1, 0.12]), opts)
    assert res.success and res.u == pytest.approx([1.0, 1.0], abs=1e-8)
    assert opts.relax_shift <= model.shift <= opts.relax_max_shift
    # near a converged saddle the exact step is kept: from next to it, it converges there
    # (residual 1e-9 within relax_newton x tolerance = 1e6 x 1e-14)
    res = newton(model, np.array([1e-9, 1e-9]), SolverOptions(
        rtol=1e-8, force_floor=1e-6, indefinite="shift", relax_newton=1e6))
    assert res.success and np.abs(res.u).max() < 1e-12


def test_fem_solver_options_refuse_an_unknown_indefinite_mode():
    with pytest.raises(ValueError, match="indefinite"):
        SolverOptions(indefinite="ldlt")


# residual norms (N/m) of two increments of the 5.5 kPa fold creep at h = 0.25 um
CREEPING = [6.7e-03, 1.2e-01, 2.6e+00, 1.9e+00, 1.9e+00, 1.8e+00, 1.7e+00, 1.6e+00, 1.6e+00,
            1.6e+00, 1.6e+00, 1.6e+00, 1.6e+00, 1.6e+00, 1.5e+00, 1.5e+00, 1.5e+00, 1.4e+00,
            1.4e+00, 1.4e+00, 1.3e+00]  # failed after 20 iterations
RECOVERING = [1.2e-03, 3.8e-02, 7.5e-02, 2.1e-02, 9.1e-03, 1.5e-03, 8.5e-04, 6.5e-04, 4.2e-04,
              3.1e-04, 2.5e-04, 2.1e-04, 1.8e-04, 1.6e-04, 1.4e-04, 1.3e-04, 1.2e-04, 2.8e-02,
              7.0e-05, 1.1e-04, 3.0e-08]  # jumped 60-fold, converged at iteration 20


def test_fem_newton_stall_rules_stop_hopeless_increments_only():
    from fem.solve.solver import _hopeless

    opts = SolverOptions()

    def first(norms, o=opts):
        return next(((k, m) for k in range(1, len(norms) + 1) if (m := _hopeless(norms[:k], o))),
                    None)

    assert first(CREEPING) == (opts.stall_after + 1, "stalled")  # at iteration 6, not 20
    assert first(RECOVERING) is None
    # a 2-cycle just above the tolerance: no higher than its start, but cycling
    cycle = [3.0e-03, 4.1e-05] + [2.0e-05, 2.1e-05] * 9
    assert first(cycle) == (opts.cycle_after + 1, "cycling")  # at iteration 8
    assert first(cycle[:opts.cycle_after]) is None
    # a cycle whose amplitude still shrinks is left alone
    damped = [3.0e-03] + [2.0e-05 * 0.8**k * (1 + 0.5 * (k % 2)) for k in range(19)]
    assert first(damped) is None
    off = SolverOptions(stall_after=0, cycle_after=0)
    assert first(CREEPING, off) is None and first(cycle, off) is None
    # diverge_factor (off by default) comes first where set
    assert first(CREEPING, SolverOptions(diverge_factor=10.0)) == (5, "diverging")
    # late (factor 10 from iteration 10 only): the recovering increment,
    # 60-fold above its start at iteration 2 and 23-fold at 17, is still left to converge
    late = SolverOptions(diverge_factor=10.0, diverge_after=10, stall_after=0, cycle_after=0)
    assert first(CREEPING, late) == (11, "diverging")
    assert first(RECOVERING, late) is None
