"""Variable-projection core of the Prony fit: NNLS moduli inside, ln τ outside.

For fixed relaxation times the Prony series is linear in ``c = [G∞, G₁, …]``, so
the moduli come from non-negative least squares (Lawson–Hanson) on the weighted
design matrix, and only ``z = ln τ`` is optimised, by a bounded trust-region
least-squares (:func:`scipy.optimize.least_squares`) with Kaufman's
approximation of the variable-projection Jacobian,
``J = P⊥ (∂A/∂z) c`` with ``P⊥`` the projector off the active columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares, nnls

from afmconfocal.rheology.prony import design_matrix, dlntau_design_matrix

__all__ = ["Problem", "Solution", "solve_fixed", "merge_close"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Problem:
    """A weighted Prony least-squares problem in scaled units.

    ``y`` are the data divided by ``scale`` (storage rows then loss rows for a
    frequency sweep), ``w`` the weights of the scaled residuals and ``rows``
    the usable rows of the full design matrix.
    """

    x: FloatArray
    domain: str  # "frequency" or "time"
    y: FloatArray
    w: FloatArray
    rows: NDArray[np.bool_]
    scale: float
    plateau: bool
    z_lo: float
    z_hi: float

    @property
    def m(self) -> int:
        """Number of usable residuals."""
        return int(self.rows.sum())

    def _kw(self) -> dict[str, FloatArray]:
        return {"omega_rad_s": self.x} if self.domain == "frequency" else {"t_s": self.x}

    def design(self, tau: FloatArray) -> FloatArray:
        """Weighted design matrix on the usable rows."""
        a = design_matrix(tau, plateau=self.plateau, **self._kw())
        return a[self.rows] * self.w[:, None]

    def ddesign(self, tau: FloatArray) -> FloatArray:
        """Weighted ∂A/∂ln τ (mode columns only) on the usable rows."""
        return dlntau_design_matrix(tau, **self._kw())[self.rows] * self.w[:, None]

    @property
    def target(self) -> FloatArray:
        """Weighted data on the usable rows."""
        return self.y[self.rows] * self.w


@dataclass(frozen=True)
class Solution:
    """Best fit for one number of modes, in scaled units (``c`` times ``scale`` is Pa)."""

    tau: FloatArray
    c: FloatArray
    rss: float
    nfev: int

    @property
    def k(self) -> int:
        """Number of free, non-zero parameters (moduli and their τ, plus G∞)."""
        n_plateau = 1 if self.c.size > self.tau.size and self.c[0] > 0 else 0
        return int(2 * np.count_nonzero(self.c[-self.tau.size:] > 0) + n_plateau) \
            if self.tau.size else n_plateau


def _linear(p: Problem, z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    tau = np.exp(z)
    a = p.design(tau)
    c, _ = nnls(a, p.target, maxiter=50 * a.shape[1] + 50)
    return c, a @ c - p.target, a


def _optimise(p: Problem, z0: FloatArray, max_nfev: int) -> Solution:
    cache: dict[str, object] = {}

    def fun(z: FloatArray) -> FloatArray:
        c, r, a = _linear(p, z)
        cache.update(z=z.copy(), c=c, a=a)
        return r

    def jac(z: FloatArray) -> FloatArray:
        if "z" not in cache or not np.array_equal(cache["z"], z):
            fun(z)
        c, a = cache["c"], cache["a"]
        off = 1 if p.plateau else 0
        d = p.ddesign(np.exp(z)) * c[off:]
        active = c > 0
        if active.any():
            q, _ = np.linalg.qr(a[:, active])
            d = d - q @ (q.T @ d)
        return d

    eps = 1e-9 * (p.z_hi - p.z_lo)
    z0 = np.clip(np.sort(z0), p.z_lo + eps, p.z_hi - eps)
    if z0.size == 0:
        c, r, _ = _linear(p, z0)
        return Solution(np.zeros(0), c, float(r @ r), 1)
    res = least_squares(fun, z0, jac=jac, bounds=(p.z_lo, p.z_hi), method="trf",
                        x_scale=1.0, xtol=1e-8, ftol=1e-9, gtol=1e-9, max_nfev=max_nfev)
    z = np.sort(res.x)
    c, r, _ = _linear(p, z)
    return Solution(np.exp(z), c, float(r @ r), int(res.nfev))


def solve_fixed(
    p: Problem,
    n: int,
    previous: Solution | None,
    rng: np.random.Generator,
    *,
    n_random: int = 2,
    n_insert: int = 2,
    max_nfev: int = 200,
) -> Solution:
    """Best of several starts for ``n`` modes.

    Starts: ``n`` log-uniform τ across the window; the previous (smaller)
    solution with modes inserted in its widest gaps (two variants: the first
    insertion in the widest or the second-widest gap; ``n_insert`` of them);
    ``n_random`` random sets.
    """
    starts = [np.linspace(p.z_lo, p.z_hi, n + 2)[1:-1]]
    if previous is not None and 0 < previous.tau.size < n:
        for first in (0, 1)[:n_insert]:
            z = np.log(previous.tau)
            while z.size < n:
                edges = np.concatenate([[p.z_lo], np.sort(z), [p.z_hi]])
                gaps = np.diff(edges)
                order = np.argsort(gaps)[::-1]
                g = order[min(first, order.size - 1)] if z.size == previous.tau.size else order[0]
                z = np.append(z, edges[g] + 0.5 * gaps[g])
            starts.append(z)
    for _ in range(n_random):
        starts.append(np.sort(rng.uniform(p.z_lo, p.z_hi, n)))
    best: Solution | None = None
    for z0 in starts:
        sol = _optimise(p, z0, max_nfev)
        if best is None or sol.rss < best.rss * (1 - 1e-9):
            best = sol
    assert best is not None
    return best


def merge_close(p: Problem, sol: Solution, ratio: float, max_nfev: int = 200) -> Solution:
    """Drop zero modes, merge neighbours with τ ratio below ``ratio``, and re-optimise.

    Merged modes sit at the G-weighted mean of ln τ; the merged set is polished by
    variable projection and merged again until no pair is closer than ``ratio``.
    """
    for _ in range(5):
        off = 1 if p.plateau else 0
        g = sol.c[off:]
        keep = g > 0
        tau, g = sol.tau[keep], g[keep]
        z = np.log(tau)
        groups: list[list[int]] = []
        for i in range(tau.size):
            if groups and z[i] - z[groups[-1][0]] < np.log(ratio):
                groups[-1].append(i)
            else:
                groups.append([i])
        merged = np.array([np.average(z[gr], weights=g[gr]) for gr in groups])
        if len(groups) == sol.tau.size:
            return sol
        if len(groups) == tau.size:  # only zero modes removed: no re-optimisation needed
            c, r, _ = _linear(p, z)
            return Solution(tau, c, float(r @ r), sol.nfev)
        sol = _optimise(p, merged, max_nfev)
    return sol
