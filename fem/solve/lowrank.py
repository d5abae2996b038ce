"""A :class:`~fem.solve.solver.Model` whose tangent may carry low-rank terms (self-contact).

Self-contact couples surface DOFs far apart in the band ordering; adding those entries
to the sparse pattern would widen the band by orders of magnitude. Instead the items
return ``Evaluation.lowrank`` (``sum_p k_p v_p v_p^T``) and each linear solve uses the
Woodbury identity with the banded (or sparse) factorisation of the rest::

    (A + V D V^T)^-1 b = y - Z (D^-1 + V^T Z)^-1 V^T y,   y = A^-1 b,  Z = A^-1 V,

i.e. one factorisation and ``1 + p`` back-substitutions for ``p`` active pairs. The
banded solver needs fewer: it solves ``A y = b``, forms the capacitance
``V^T A^-1 V`` by forward substitutions that start at the fold's rows
(:meth:`fem.solve.linsolve.LinearSolver.capacitance`) and solves once more for ``A^-1 V w``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fem.solve.solver import Model

__all__ = ["CoupledModel", "CoupledTangent"]


@dataclass
class CoupledTangent:
    """Sparse part ``A`` (reduced CSR) plus ``V diag(k) V^T`` (``V`` reduced, CSC)."""

    A: sp.csr_matrix
    V: sp.csc_matrix | None
    k: np.ndarray | None


class CoupledModel(Model):
    """Model with Woodbury-coupled low-rank tangent terms (same constructor)."""

    def evaluate(self, u: np.ndarray, matrix: bool = True):
        t0 = time.perf_counter()
        evs = [it.evaluate(u, matrix=matrix) for it in self.items]
        energy = sum(e.energy for e in evs)
        r = np.sum([e.vector for e in evs], axis=0)
        self.reaction = float(np.hypot.reduce([e.reaction for e in evs]))
        if not matrix:
            self.timings.assembly += time.perf_counter() - t0
            return energy, r, None
        A = self.pattern.matrix([e.matrix for e in evs])
        low = [e.lowrank for e in evs if e.lowrank is not None and len(e.lowrank.k)]
        V = k = None
        if low:
            dofs = np.concatenate([lr.dofs for lr in low])
            vals = np.concatenate([lr.values for lr in low])
            k = np.concatenate([lr.k for lr in low])
            red = self.pattern.reduced[dofs]
            keep = red >= 0
            cols = np.repeat(np.arange(len(k)), dofs.shape[1]).reshape(dofs.shape)
            V = sp.csc_matrix((vals[keep], (red[keep], cols[keep])),
                              shape=(A.shape[0], len(k)))
        self.timings.assembly += time.perf_counter() - t0
        return energy, r, CoupledTangent(A, V, k)

    def shifted(self, K, s: float):
        if not isinstance(K, CoupledTangent):
            return super().shifted(K, s)
        return CoupledTangent(super().shifted(K.A, s), K.V, K.k)

    def solve(self, K, b: np.ndarray, require: str = "any") -> np.ndarray | None:
        """``require`` applies to the sparse part (with ``k > 0`` the low-rank terms
        keep a positive definite matrix so)."""
        if not isinstance(K, CoupledTangent):
            return super().solve(K, b, require)
        if K.V is None:
            return super().solve(K.A, b, require)
        Vd = K.V.toarray()
        if self.linear.capacitance_pays(K.V.shape[1]):
            y = super().solve(K.A, b, require)
            if y is None:
                return None
            s0 = self.linear.solve_time
            C = self.linear.capacitance(Vd)
            Z = self.linear.resolve(Vd) if C is None else None
            M = np.diag(1.0 / K.k) + (C if C is not None else K.V.T @ Z)
            w = np.linalg.solve(M, K.V.T @ y)
            x = y - (Z @ w if C is None else self.linear.resolve(K.V @ w))
            self.timings.solve += self.linear.solve_time - s0
            return x
        X = super().solve(K.A, np.column_stack([b, Vd]), require)
        if X is None:
            return None
        y, Z = X[:, 0], X[:, 1:]
        M = np.diag(1.0 / K.k) + K.V.T @ Z
        w = np.linalg.solve(M, K.V.T @ y)
        return y - Z @ w
