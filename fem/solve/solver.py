"""Newton-Raphson with line search and automatic incrementation along a probe path.

The model is a list of items (see :mod:`fem.core.items`) on one displacement vector with
homogeneous Dirichlet constraints. Each increment: a tangent predictor (the linearised
response to the load change),
Newton iterations with a backtracking line search on the incremental potential (falls
back to the residual norm), a det F > 0 guard on every trial state, cutback on failure
and growth after easy increments. A run never returns NaN: it either reaches the end
or stops with a message and the last converged state.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from fem.core.assembly import SparsePattern
from fem.core.items import HOOKS, Item
from fem.core.path import ProbePath
from fem.solve.backends import BACKENDS, solver_factory
from fem.solve.linsolve import LinearBackend, single_threaded_blas

__all__ = ["Model", "NewtonResult", "RunResult", "SolverOptions", "extrapolated_predictor",
           "newton", "run", "tangent_predictor"]


@dataclass(frozen=True)
class SolverOptions:
    """Increment and Newton controls (times in s); a scene's ``[solver]`` table
    (validated by :mod:`fem.problem.spec`, whose defaults these are).

    The line search accepts the full Newton step if the potential decreases (Armijo) or
    the residual grows by less than ``full_step_growth``; shorter steps must decrease
    the potential or the residual.
    ``freeze_after`` (iterations; 0 never) fixes the items' discontinuous selections
    (self-contact's segment and closest feature, :meth:`Model.freeze`) for the rest of
    an increment that has not converged by then: Newton otherwise 2-cycles where the
    selection switches between two iterates.
    An increment whose last three residual norms all exceed ``diverge_factor`` times
    its first, from iteration ``diverge_after`` on, is abandoned as diverging (a cutback
    then instead of after ``max_iterations``), except at the smallest increments (within
    4 ``min_increment``). Off by default. Early (``diverge_after = 4``) it saves
    iterations in the slow part of a fold snap, but a crease is a subcritical instability
    and Newton's long way into the creased state is how it nucleates (measured: with a
    factor of 10 from iteration 4 the coarse 8 kPa scene, h = 0.5 um, followed the smooth
    branch to x = 11 um without a fold; without it the fold forms). Late (factor 10 from
    iteration 10) it ended only increments that would not have converged in 1155 logged
    Newton solves of two folding scenes (the longest converged one took 14 iterations,
    none above 1.6 times its first residual after iteration 10), saving 6.6 % of one
    scene's iterations; a folding run can still take another path with it, since the
    next solve's factorisation (Cholesky or block LDL^T) follows the last tangent
    (docs/notes/speed23.md, session 14).
    An increment is abandoned as *stalled* (``stall_after`` iterations or more; 0 never)
    when its last ``stall_window`` residual norms all exceed ``stall_factor`` times its
    first and each lies within ``stall_band`` of the one before: after the residual
    jumped, the line search creeps along an indefinite valley and does not come back
    within ``max_iterations`` (measured on the 5.5 kPa fold creep at 0.25 um: 17-20 % of
    the Newton iterations went into such increments, and over 14 600 logged iterations
    the rule never stopped an increment that converged), except at the smallest
    increments, as for ``diverge_factor``. Likewise as *cycling* (``cycle_after``
    iterations or more; 0 never) when each of its last ``cycle_window`` norms from the
    third on is within ``cycle_tol`` of the one two before: a 2-cycle that freezing the
    selections did not break (over 19 800 logged iterations of the creep it stopped only
    increments that failed, saving 5 % of the iterations).
    Items with ``adapt`` (adaptive damping) are told to stiffen after a failed
    increment shorter than ``adapt_below * max_increment`` and to relax after each
    easy increment at least that long (so the damping stays up through a snap).
    ``max_wall_time`` (s) ends a run, unsuccessfully, at the first converged increment
    past that wall-clock budget (a benchmark or a sweep keeps what it has).
    ``max_corrections`` bounds the re-solves of an increment whose converged state an
    item corrects (the implex cohesive law's damage). ``predictor`` is ``"tangent"``
    (solve with the converged tangent for the load change, as a code with the probe as
    a prescribed DOF linearises its motion), ``"extrapolate"`` (linear extrapolation
    from the last two converged states of the same path phase, no factorisation; the
    tangent predictor where there are none) or ``"none"``.

    ``relax_below`` (a fraction of ``max_increment``; 0 never): an increment shorter than
    that which Newton fails is solved again, from the same trial state, by
    :func:`relax` (at most ``relax_iterations``; shift ``relax_shift`` raised by
    ``relax_raise`` until positive definite, at most ``relax_max_shift``; plain Newton
    within ``relax_newton`` times the tolerance) before it is cut back. It passes
    snaps that the adaptive damping alone does not (the re-bonding fold under the probe
    with ``max_scale = 64``); on the paper's 5.5 kPa fold creep at 0.25 um it does not
    save time (docs/benchmarks.md), so it is off in the paper scenes.

    ``step_control`` is ``"iterations"`` (the next increment grows by ``growth`` after
    an easy one, a failed one is cut by ``cutback``) or ``"error"``: as that, but sized
    also from the items' error estimates (:meth:`Model.step_error`, the implex damage
    lag over its tolerance, ``rho``), as an ODE integrator sizes its steps: an increment
    rejected for its error is cut to ``0.8 / rho`` of itself where that is shorter than
    ``cutback`` (at least 0.1), and after a converged one the next is at most
    ``0.8 / rho`` times it (at least half), so that the increments follow the damage
    front instead of being rejected at it.

    ``linear_solver`` names the back end (:func:`fem.solve.backends.solver_factory`);
    ``linear_threads`` is the MKL thread count of PARDISO (the banded solver and SuperLU
    run single-threaded).

    ``indefinite`` is ``"lu"`` (a tangent that is not positive definite is solved
    exactly: pinned Cholesky, else banded LU) or ``"shift"`` (away from convergence,
    beyond ``relax_newton`` times the tolerance, a tangent that the pinned Cholesky does
    not factor is shifted by a multiple of its diagonal until a Cholesky succeeds: a
    Levenberg step that descends, one Cholesky per try instead of an LU of 3-6;
    measured on the 0.25 um fold creep: 2x faster to x = 9.5 um). ``"shift"`` can lead
    a snap to another branch than the LU steps, so the paper scenes keep ``"lu"``.

    An increment has converged when ``|r_free| <= rtol * max(|reactions|, force_floor)``
    (N/m) or when the last Newton correction is below ``utol * length_scale`` (m, the
    model's smallest element; this ends iterations stalled at round-off).
    """

    initial_increment: float = 0.05
    max_increment: float = 0.25
    min_increment: float = 1e-6
    rtol: float = 1e-6
    force_floor: float = 1e-12
    utol: float = 1e-10
    max_iterations: int = 12
    easy_iterations: int = 4
    growth: float = 1.5
    cutback: float = 0.25
    line_search: bool = True
    full_step_growth: float = 100.0
    max_backtracks: int = 10
    predictor: str = "tangent"
    linear_solver: str = "auto"
    linear_threads: int = 1
    max_corrections: int = 4
    freeze_after: int = 6
    diverge_factor: float = float("inf")
    diverge_after: int = 4
    stall_after: int = 6
    stall_factor: float = 10.0
    stall_window: int = 4
    stall_band: tuple = (0.7, 1.3)
    cycle_after: int = 8
    cycle_window: int = 6
    cycle_tol: float = 0.05
    adapt_below: float = 0.01
    max_wall_time: float = float("inf")
    relax_below: float = 0.0
    relax_iterations: int = 150
    relax_shift: float = 1e-4
    relax_max_shift: float = 1e3
    relax_raise: float = 3.0
    relax_newton: float = 30.0
    indefinite: str = "lu"
    step_control: str = "iterations"

    def __post_init__(self):
        if self.linear_solver not in BACKENDS:
            raise ValueError(f"[solver] linear_solver must be one of {', '.join(BACKENDS)}, "
                             f"not {self.linear_solver!r}")
        if int(self.linear_threads) < 1:
            raise ValueError(f"[solver] linear_threads must be >= 1, not "
                             f"{self.linear_threads!r}")
        if self.predictor not in ("tangent", "extrapolate", "none"):
            raise ValueError(f"[solver] predictor must be 'tangent', 'extrapolate' or "
                             f"'none', not {self.predictor!r}")
        if self.indefinite not in ("lu", "shift"):
            raise ValueError(f"[solver] indefinite must be 'lu' or 'shift', not "
                             f"{self.indefinite!r}")
        if self.step_control not in ("iterations", "error"):
            raise ValueError(f"[solver] step_control must be 'iterations' or 'error', not "
                             f"{self.step_control!r}")


@dataclass
class Timings:
    """Accumulated wall times in s."""

    assembly: float = 0.0
    factorisation: float = 0.0
    solve: float = 0.0
    line_search: float = 0.0


class Model:
    """Items on a common displacement vector with fixed (zero) DOFs.

    Parameters
    ----------
    items : sequence of Item
        The scene's physical effects (fixed at construction: the tangent's pattern and
        the items with each optional hook, :attr:`hooked`, are found once).
    n_dofs : int
        Number of DOFs.
    fixed : ndarray of int
        Constrained DOF indices (zero displacement).
    linear_solver : str or callable
        A back end's name for :func:`~fem.solve.backends.solver_factory`, or a factory
        ``f(indptr, indices, ordering)`` returning a set-up solver.
    ordering : ndarray, optional
        Band-reducing permutation of the free DOFs (new -> old) for the banded solver.
    """

    def __init__(self, items: Sequence[Item], n_dofs: int, fixed: np.ndarray,
                 linear_solver: str | Callable = "auto",
                 ordering: np.ndarray | None = None):
        self.items = list(items)
        for it in self.items:
            if not isinstance(it, Item):
                raise TypeError(f"a model's items must subclass fem.core.items.Item, not "
                                f"{type(it).__name__}")
        # the items that override each optional hook (the others' are no-ops): found once
        self.hooked = {hook: [it for it in self.items if type(it).overrides(hook)]
                       for hook in HOOKS}
        self.n_dofs = n_dofs
        free = np.ones(n_dofs, dtype=bool)
        free[np.asarray(fixed, dtype=np.int64)] = False
        self.free = free
        self.pattern = SparsePattern(n_dofs, free, [it.pattern() for it in self.items])
        factory = linear_solver if callable(linear_solver) else solver_factory(linear_solver)
        self.linear = factory(self.pattern.indptr, self.pattern.indices, ordering)
        if not isinstance(self.linear, LinearBackend):
            raise TypeError(f"a linear-solver factory must return a "
                            f"fem.solve.linsolve.LinearBackend, not {type(self.linear).__name__}")
        self.timings = Timings()
        self.length_scale = 1.0
        self.reaction = 0.0
        self.shift = 0.0  # the last diagonal shift that made a tangent definite (relative)

    def update(self, t: float) -> None:
        """Items' prescribed loading at the trial time ``t`` (s)."""
        for it in self.hooked["update"]:
            it.update(t)

    def commit(self, u: np.ndarray) -> None:
        """Items' history from the converged state ``u``."""
        for it in self.hooked["commit"]:
            it.commit(u)

    def revert(self) -> None:
        """Items' trial state back to the last commit."""
        for it in self.hooked["revert"]:
            it.revert()

    def admissible(self, u: np.ndarray) -> bool:
        return np.all(np.isfinite(u)) and all(it.admissible(u) for it in self.hooked["admissible"])

    def correct(self, u: np.ndarray, small_step: bool = False) -> str:
        """Items' check of a converged state (an explicit law's history):
        ``"ok"``, ``"corrected"`` (solve the increment again) or ``"reject"`` (cut back)."""
        out = [it.correct(u, small_step) for it in self.hooked["correct"]]
        return "reject" if "reject" in out else "corrected" if "corrected" in out else "ok"

    def step_error(self) -> float:
        """The largest of the items' errors of the last checked state relative to their
        tolerances (:meth:`fem.core.items.Item.step_error`; 0 where none estimates one)."""
        return max((it.step_error() for it in self.hooked["step_error"]), default=0.0)

    def adapt(self, harder: bool) -> None:
        """Items' adaptive regularisation (see ``SolverOptions.adapt_below``)."""
        for it in self.hooked["adapt"]:
            it.adapt(harder)

    def freeze(self, u: np.ndarray) -> None:
        """Items' fixing of discontinuous selections at ``u`` until the next
        commit or revert (see ``SolverOptions.freeze_after``)."""
        for it in self.hooked["freeze"]:
            it.freeze(u)

    def evaluate(self, u: np.ndarray, matrix: bool = True):
        """Total energy, residual and (reduced CSR) tangent."""
        t0 = time.perf_counter()
        evs = [it.evaluate(u, matrix=matrix) for it in self.items]
        energy = sum(e.energy for e in evs)
        r = np.sum([e.vector for e in evs], axis=0)
        K = self.pattern.matrix([e.matrix for e in evs]) if matrix else None
        self.reaction = float(np.hypot.reduce([e.reaction for e in evs]))
        self.timings.assembly += time.perf_counter() - t0
        return energy, r, K

    def shifted(self, K, s: float):
        """The tangent with ``s |K_ii|`` added to its diagonal (see :func:`relax`)."""
        A = K.copy()
        A.data[self.pattern.diagonal] *= 1.0 + s * np.sign(A.data[self.pattern.diagonal])
        return A

    def solve(self, K, b: np.ndarray, require: str = "any") -> np.ndarray | None:
        """``K^-1 b``; ``require`` as :meth:`fem.solve.linsolve.LinearSolver.solve` (None when
        the matrix is not as required)."""
        f0, s0 = self.linear.factor_time, self.linear.solve_time
        x = self.linear.solve(K, b, require) if require != "any" else \
            self.linear.solve(K, b)
        self.timings.factorisation += self.linear.factor_time - f0
        self.timings.solve += self.linear.solve_time - s0
        return x


@dataclass
class NewtonResult:
    """Outcome of one increment's Newton iterations."""

    u: np.ndarray
    success: bool
    iterations: int
    norms: list = field(default_factory=list)
    message: str = ""
    tangent: object = None  # reduced tangent at ``u`` (reused by the next predictor)
    residual: np.ndarray | None = None


def _tolerance(model: Model, r: np.ndarray, opts: SolverOptions) -> float:
    """``rtol`` times the norm of the constraint and external-body reactions (as FElupe)."""
    reaction = np.hypot(np.linalg.norm(r[~model.free]), model.reaction)
    return opts.rtol * max(reaction, opts.force_floor)


def _settled(model: Model, u: np.ndarray, r: np.ndarray, K, it: int, norms: list,
             du_max: float, opts: SolverOptions) -> NewtonResult | None:
    """The outcome of an iterate whose residual norm is ``norms[-1]``, if it ends the
    iterations: non-finite, converged, or stalled below ``utol``."""
    norm = norms[-1]
    if not np.isfinite(norm):
        return NewtonResult(u, False, it, norms, "non-finite residual")
    if norm <= _tolerance(model, r, opts):
        return NewtonResult(u, True, it, norms, "converged", K, r)
    if du_max <= opts.utol * model.length_scale:
        return NewtonResult(u, True, it, norms, "converged (correction below utol)", K, r)
    return None


def _hopeless(norms: list, opts: SolverOptions) -> str:
    """``"diverging"``, ``"stalled"``, ``"cycling"`` or ``""``: whether the residual norms
    of an increment show that it will not converge (see :class:`SolverOptions`)."""
    if (len(norms) > max(opts.diverge_after, 3)
            and min(norms[-3:]) > opts.diverge_factor * norms[0]):
        return "diverging"
    m = opts.stall_window
    if opts.stall_after and len(norms) > max(opts.stall_after, m - 1):
        last = np.asarray(norms[-m:])
        ratios = last[1:] / last[:-1]
        lo, hi = opts.stall_band
        if np.all(last > opts.stall_factor * norms[0]) and np.all((ratios >= lo)
                                                                  & (ratios <= hi)):
            return "stalled"
    m = opts.cycle_window
    if opts.cycle_after and len(norms) > max(opts.cycle_after, m - 1):
        last = np.asarray(norms[-m:])
        if np.all(np.abs(last[2:] / last[:-2] - 1.0) < opts.cycle_tol):
            return "cycling"
    return ""


def _newton_step(model: Model, K, rf: np.ndarray, opts: SolverOptions,
                 close: bool) -> np.ndarray:
    """``-K^-1 r``; with ``indefinite = "shift"`` a tangent that the pinned Cholesky does
    not factor is shifted by a multiple ``s`` of its diagonal until it is positive
    definite (a Levenberg step, one Cholesky per try) instead of being solved by LU,
    unless the iterate is ``close`` to convergence (there the exact step converges to a
    saddle point too). ``s`` starts at half the last one that worked (``Model.shift``,
    at least ``relax_shift``) and is raised by ``relax_raise`` per try."""
    if opts.indefinite != "shift" or close:
        return model.solve(K, -rf)
    x = model.solve(K, -rf, "pinned")
    s = max(0.5 * model.shift, opts.relax_shift)
    while x is None and s <= opts.relax_max_shift:
        x = model.solve(model.shifted(K, s), -rf, "definite")
        if x is not None:
            model.shift = s
        s *= opts.relax_raise
    return model.solve(K, -rf) if x is None else x


def newton(model: Model, u0: np.ndarray, opts: SolverOptions,
           patient: bool = False) -> NewtonResult:
    """Newton-Raphson with backtracking line search from the trial state ``u0``
    (``patient``: no early exit as diverging, for the smallest increments)."""
    u = u0.copy()
    free = model.free
    norms: list[float] = []
    du_max = np.inf
    try:
        energy, r, K = model.evaluate(u, matrix=True)
    except FloatingPointError as exc:
        return NewtonResult(u0, False, 0, norms, str(exc))
    for it in range(opts.max_iterations + 1):
        if it and it == opts.freeze_after:
            model.freeze(u)
            energy, r, K = model.evaluate(u, matrix=True)
        rf = r[free]
        norm = float(np.linalg.norm(rf))
        norms.append(norm)
        if (done := _settled(model, u, r, K, it, norms, du_max, opts)) is not None:
            return done
        if it == opts.max_iterations:
            break
        if not patient and (hopeless := _hopeless(norms, opts)):
            return NewtonResult(u, False, it, norms, hopeless)
        du = np.zeros_like(u)
        close = norm <= opts.relax_newton * _tolerance(model, r, opts)
        du[free] = _newton_step(model, K, rf, opts, close)
        if not np.all(np.isfinite(du)):
            return NewtonResult(u, False, it, norms, "linear solve failed")
        du_max = float(np.abs(du).max())
        t0 = time.perf_counter()
        slope = float(rf @ du[free])
        alpha, accepted, K_t = 1.0, False, None
        for k in range(opts.max_backtracks + 1):
            ut = u + alpha * du
            if model.admissible(ut):
                try:  # the full step is usually accepted: assemble its tangent at once
                    e_t, r_t, K_t = model.evaluate(ut, matrix=k == 0)
                except FloatingPointError:  # det F <= 0 somewhere: backtrack
                    e_t = np.inf
                if np.isfinite(e_t):
                    armijo = slope < 0 and e_t <= energy + 1e-4 * alpha * slope
                    # the full step may raise the residual a little (contact-set changes
                    # of a semi-smooth Newton); shorter steps must decrease it
                    limit = opts.full_step_growth if k == 0 else 1 - 1e-4 * alpha
                    decrease = np.linalg.norm(r_t[free]) < limit * norm
                    if not opts.line_search or armijo or decrease:
                        accepted = True
                        break
            alpha *= 0.5
        model.timings.line_search += time.perf_counter() - t0
        if not accepted:
            return NewtonResult(u, False, it + 1, norms, "line search failed")
        u, energy, r, K = ut, e_t, r_t, K_t
        if K is None:
            energy, r, K = model.evaluate(u, matrix=True)
    return NewtonResult(u, False, opts.max_iterations, norms, "too many iterations")


def relax(model: Model, u0: np.ndarray, opts: SolverOptions,
          patient: bool = False) -> NewtonResult:
    """Pseudo-transient continuation of one increment from the trial state ``u0``.

    Solves the same equations as :func:`newton`, but each correction solves
    ``(K + s D) du = -r`` with ``D = |diag K|`` and a shift ``s`` (relative, starting at
    ``relax_shift``) that is raised by ``relax_raise`` until the shifted tangent is positive
    definite (a plain Cholesky succeeds) and the step lowers the incremental potential
    (Armijo; a step backtracked below a tenth raises the shift instead), then lowered
    after each full step (by the residual's ratio, at least halved: the switched
    evolution relaxation of Kelley & Keyes, SIAM J. Numer. Anal. 35 (1998) 508) or
    raised fourfold after a shortened one. Far from equilibrium it is a damped descent
    on the potential that walks through a snap (the fold tip's advance) instead of
    asking Newton to jump it; within ``relax_newton`` times the tolerance the shift is
    dropped: plain Newton, which also converges to the saddle points that a loaded
    crease can rest on. ``patient`` is accepted for the signature of :func:`newton`.
    """
    u = u0.copy()
    free = model.free
    norms: list[float] = []
    s = opts.relax_shift
    floor = 1e-6 * opts.relax_shift  # the smallest positive shift
    du_max = np.inf
    try:
        energy, r, K = model.evaluate(u, matrix=True)
    except FloatingPointError as exc:
        return NewtonResult(u0, False, 0, norms, str(exc))
    for it in range(opts.relax_iterations + 1):
        rf = r[free]
        norm = float(np.linalg.norm(rf))
        norms.append(norm)
        if (done := _settled(model, u, r, K, it, norms, du_max, opts)) is not None:
            return done
        if it == opts.relax_iterations:
            break
        accepted = False
        if norm <= opts.relax_newton * _tolerance(model, r, opts):
            s = 0.0  # close: plain Newton (it converges to a saddle too)
        elif s == 0.0:
            s = opts.relax_shift
        while s <= opts.relax_max_shift:
            du_f = model.solve(model.shifted(K, s), -rf, "definite" if s > 0 else "any")
            if du_f is None or not np.all(np.isfinite(du_f)):
                s = max(opts.relax_raise * s, floor)
                continue
            du = np.zeros_like(u)
            du[free] = du_f
            slope = float(rf @ du_f)
            alpha = 1.0
            t0 = time.perf_counter()
            while alpha >= 0.1:  # a shorter step is better bought by a larger shift
                ut = u + alpha * du
                if model.admissible(ut):
                    try:  # the full step is the usual one: assemble its tangent at once
                        e_t, r_t, K_t = model.evaluate(ut, matrix=alpha == 1.0)
                    except FloatingPointError:
                        e_t = np.inf
                    if np.isfinite(e_t) and slope < 0 and e_t <= energy + 1e-4 * alpha * slope:
                        accepted = True
                        break
                    if (np.isfinite(e_t) and s == 0
                            and np.linalg.norm(r_t[free]) < (1 - 1e-4 * alpha) * norm):
                        accepted = True  # plain Newton near a saddle: the residual decreases
                        break
                alpha *= 0.5
            model.timings.line_search += time.perf_counter() - t0
            if accepted:
                break
            s = max(opts.relax_raise * s, floor)
        if not accepted:
            return NewtonResult(u, False, it + 1, norms, "relaxation: no descent step")
        if s > 0:  # lower the shift after a full step (by the residual's ratio), else raise it
            norm_t = float(np.linalg.norm(r_t[free]))
            s = max(s * min(0.5, max(norm_t / norm, 0.01)), floor) if alpha == 1.0 else 4 * s
        du_max = float(np.abs(alpha * du).max())
        u, energy, r, K = ut, e_t, r_t, K_t
        if K is None:  # a shortened step: its tangent was not assembled
            energy, r, K = model.evaluate(u, matrix=True)
    return NewtonResult(u, False, opts.relax_iterations, norms, "relaxation: too many iterations")


def tangent_predictor(model: Model, u: np.ndarray, t: float, t_new: float,
                      eps: float = 1e-6, K=None) -> np.ndarray:
    """Linearised response to the load change from ``t`` to ``t_new`` at the state ``u``.

    Solves ``K(u, t) du = -(dr/dt) (t_new - t)`` with ``dr/dt`` from a forward difference
    over ``eps (t_new - t)`` (so the contact set of ``t`` is kept), then halves ``du``
    (at most twice) until the predicted state is admissible and has a smaller residual
    than ``u``.
    ``K`` (the tangent at ``u`` of the last increment) is reused when given; the
    residual is evaluated afresh (damping and history items change it at the commit).
    Returns ``u`` unchanged when nothing loads or no prediction helps.
    """
    dt = t_new - t
    model.update(t)
    if K is None:
        _, r0, K = model.evaluate(u, matrix=True)
    else:
        _, r0, _ = model.evaluate(u, matrix=False)
    model.update(t + eps * dt)
    _, r1, _ = model.evaluate(u, matrix=False)
    model.update(t_new)
    dr = (r1 - r0)[model.free] / eps
    if not np.any(dr):
        return u
    du = np.zeros_like(u)
    du[model.free] = model.solve(K, -dr)
    return _closer(model, u, du)


def _closer(model: Model, u: np.ndarray, du: np.ndarray) -> np.ndarray:
    """``u + du``, halved at most twice until admissible and closer to equilibrium than
    ``u`` (a prediction that needs more halving is not worth its cost); else ``u``."""
    _, r_u, _ = model.evaluate(u, matrix=False)
    norm_u = np.linalg.norm(r_u[model.free])
    for _ in range(3):
        cand = u + du
        if model.admissible(cand):
            try:
                _, r_c, _ = model.evaluate(cand, matrix=False)
            except FloatingPointError:
                r_c = None
            # keep the prediction only if it is closer to equilibrium (e.g. not at first touch)
            if r_c is not None and np.linalg.norm(r_c[model.free]) < norm_u:
                return cand
        du *= 0.5
    return u


def extrapolated_predictor(model: Model, u: np.ndarray, t: float, t_new: float,
                           previous: tuple[float, np.ndarray]) -> np.ndarray:
    """``u + (t_new - t) / (t - t_prev) (u - u_prev)`` from the previous converged state
    ``previous = (t_prev, u_prev)``, halved (at most twice) until admissible and closer to
    equilibrium than ``u``; else ``u``. No factorisation."""
    t_prev, u_prev = previous
    return _closer(model, u, (t_new - t) / (t - t_prev) * (u - u_prev))


@dataclass
class RunResult:
    """Outcome of a whole run along the probe path."""

    u: np.ndarray
    time: float
    success: bool
    message: str
    increments: int
    newton_iterations: int
    cutbacks: int
    wall_time: float
    failures: dict = field(default_factory=dict)  # cutbacks by Newton message
    relaxed: int = 0  # increments that Newton failed and the relaxation solved
    relax_failed: int = 0  # relaxations that failed too (then cut back)


def run(
    model: Model,
    path: ProbePath,
    opts: SolverOptions,
    on_converged: Callable[[float, np.ndarray, int], None] | None = None,
    progress: Callable[[float], None] | None = None,
) -> RunResult:
    """Follow ``path`` with automatic incrementation.

    Parameters
    ----------
    model : Model
        Items and constraints.
    path : ProbePath
        Probe path (its breakpoints are always hit exactly).
    opts : SolverOptions
        Increment and Newton controls.
    on_converged : callable, optional
        ``on_converged(t, u, iterations)`` after each converged increment; a truthy
        return value (a reason) ends the run there, successfully.
    progress : callable, optional
        ``progress(t)`` after each converged increment.

    Returns
    -------
    RunResult
        With the last converged state when the run stopped early.
    """
    with single_threaded_blas():  # small dense kernels: BLAS threads only cost on 2 cores
        return _run(model, path, opts, on_converged, progress)


#: Cut-back reason of an increment that an item's check rejected
_OUTRAN = "an item's history outran the increment"
#: Error-based step control (``step_control = "error"``): the target error over tolerance
_SAFETY = 0.8


def _run(model, path, opts, on_converged, progress) -> RunResult:
    t_wall = time.perf_counter()
    by_error = opts.step_control == "error"
    u = np.zeros(model.n_dofs)
    t, dt = 0.0, opts.initial_increment
    breaks = path.breakpoints()
    model.update(t)
    model.commit(u)
    n_inc = n_it = n_cut = 0
    failures: dict[str, int] = {}
    relaxations = [0, 0]  # failed, converged
    last = None
    previous = None  # (t, u) of the converged state before the last
    success, message = True, "completed"
    try:
        while t < path.t_end - 1e-12 * path.t_end:
            nxt = breaks[breaks > t + 1e-12 * path.t_end]
            t_break = nxt[0] if len(nxt) else path.t_end
            phase = path.phase_at(0.5 * (t + t_break))
            step = min(dt, opts.max_increment, t_break - t)
            if phase.start == phase.end:
                step = t_break - t  # nothing moves (elastic hold): one increment
            if t_break - (t + step) < 1e-3 * step:
                step = t_break - t
            t_new = t + step
            model.update(t_new)
            trial = u
            if (opts.predictor == "extrapolate" and previous is not None
                    and path.phase_at(0.5 * (previous[0] + t)) is phase):
                trial = extrapolated_predictor(model, u, t, t_new, previous)
            elif opts.predictor != "none":
                trial = tangent_predictor(model, u, t, t_new, K=last)
            small = step <= 4 * opts.min_increment
            solve = newton
            res = newton(model, trial, opts, patient=small)
            n_it += res.iterations
            if not res.success and step < opts.relax_below * opts.max_increment:
                model.revert()  # forget the failed iterations' frozen selections
                model.update(t_new)
                solve = relax
                res = relax(model, trial, opts)
                n_it += res.iterations
                relaxations[res.success] += 1
            for k in range(opts.max_corrections + 1):
                state = model.correct(res.u, small) if res.success else "ok"
                if state == "ok":
                    break
                if state == "reject" or k == opts.max_corrections:
                    res.success = False
                    res.message = (_OUTRAN if state == "reject"
                                   else "item corrections did not settle")
                    break
                res = solve(model, res.u, opts, patient=small)  # with the corrected history
                n_it += res.iterations
            if not res.success:
                n_cut += 1
                failures[res.message] = failures.get(res.message, 0) + 1
                dt = step * opts.cutback
                if by_error and res.message == _OUTRAN and (rho := model.step_error()) > 1:
                    dt = step * min(opts.cutback, max(0.1, _SAFETY / rho))
                model.update(t)
                model.revert()
                if step < opts.adapt_below * opts.max_increment:
                    model.adapt(True)
                last = None
                if dt < opts.min_increment:
                    success = False
                    message = (f"stopped at t = {t:.6g} s: increment {dt:.3g} s below the "
                               f"minimum {opts.min_increment:.3g} s ({res.message})")
                    break
                continue
            previous = (t, u)
            u, t = res.u, t_new
            model.commit(u)
            last = res.tangent
            n_inc += 1
            if res.iterations <= opts.easy_iterations:
                dt = max(dt, step) * opts.growth if step >= 0.999 * dt else dt
                if step >= opts.adapt_below * opts.max_increment:
                    model.adapt(False)
            if by_error and (rho := model.step_error()) > 0:
                dt = min(dt, step * max(0.5, _SAFETY / rho))
            dt = min(dt, opts.max_increment)
            if progress is not None:
                progress(t)
            if on_converged is not None and (reason := on_converged(t, u, res.iterations)):
                message = f"stopped at t = {t:.6g} s: {reason}"
                break
            if time.perf_counter() - t_wall > opts.max_wall_time:
                success = False  # stopped early: fem run exits 1, a sweep reports it
                message = (f"stopped at t = {t:.6g} s: wall-time budget of "
                           f"{opts.max_wall_time:.0f} s reached")
                break
    except KeyboardInterrupt as exc:  # the caller's to handle, never a result
        raise KeyboardInterrupt(f"interrupted at t = {t:.6g} s") from exc
    return RunResult(u=u, time=t, success=success, message=message, increments=n_inc,
                     newton_iterations=n_it, cutbacks=n_cut,
                     wall_time=time.perf_counter() - t_wall, failures=failures,
                     relaxed=relaxations[1], relax_failed=relaxations[0])
