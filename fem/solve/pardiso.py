"""MKL PARDISO (optional, ``afmconfocal[pardiso]``) for the tangents: a symmetric
indefinite ``L D L^T`` with a nested-dissection ordering, analysed once per pattern.

The tangent's sparsity pattern is fixed for a mesh (self-contact enters by the Woodbury
identity, :mod:`fem.solve.lowrank`), so PARDISO's symbolic analysis (phase 11: METIS nested
dissection, the supernodal structure) runs once, at the first solve, and every further
tangent costs only a numeric factorisation (phase 22) and a solve (phase 33). The matrix
type is real symmetric indefinite (``mtype = -2``, upper triangle): Bunch-Kaufman pivoting
within supernodes, with tiny pivots perturbed (``iparm[9] = 8``: by ``1e-8`` times the
norm) and up to two steps of iterative refinement where that happened. Each numeric
factorisation reports the inertia (``iparm[21]``, ``iparm[22]``: the numbers of positive
and negative eigenvalues, by Sylvester's law exact when no pivot was perturbed), which
gives the banded solver's ``require`` answers without a Cholesky: ``"definite"`` is
no negative (or perturbed) pivot, ``"pinned"`` at most ``max_pins`` negative ones.

A solve of an indefinite or perturbed factorisation is checked (relative residual at
most ``residual_tol``); where it fails, and where PARDISO reports an error, the tangent
goes to the banded solver (:class:`fem.solve.linsolve.LinearSolver`) set up on the same
pattern, which is the fallback in any case.

``cholesky_first`` (the back end ``"banded+pardiso"``, the default where pypardiso is
installed) keeps the banded Cholesky for the definite tangents, where on the structured
mesh's narrow band it is faster than PARDISO, and hands PARDISO only the tangents that
the Cholesky cannot factor, and the next ones until one is definite again (a fold's
creep stays indefinite for many iterations). The Cholesky's factor also gives the
self-contact capacitance by forward substitutions (:mod:`fem.solve.lowrank`).

MKL runs with ``threads`` OpenMP threads during the PARDISO calls only (default 1: on a
shared 2-core machine the second thread rarely pays; the count is reported as
``threads``).
"""

from __future__ import annotations

import contextlib
import ctypes
import time

import numpy as np
import scipy.sparse as sp

from fem.solve.linsolve import LinearBackend

__all__ = ["PardisoError", "PardisoSolver", "load_mkl"]

_MKL = None


class PardisoError(RuntimeError):
    """A PARDISO phase returned a non-zero error code."""


def load_mkl() -> ctypes.CDLL:
    """The ``mkl_rt`` library as located by pypardiso (ImportError without it)."""
    global _MKL
    if _MKL is None:
        import pypardiso

        lib = pypardiso.PyPardisoSolver().libmkl
        lib.pardiso.restype = None
        lib.MKL_Set_Num_Threads_Local.restype = ctypes.c_int
        lib.MKL_Set_Num_Threads_Local.argtypes = [ctypes.c_int]
        _MKL = lib
    return _MKL


_I32 = ctypes.POINTER(ctypes.c_int32)
_F64 = ctypes.POINTER(ctypes.c_double)


class PardisoSolver(LinearBackend):
    """Symmetric indefinite PARDISO on a fixed CSR pattern (same interface as
    :class:`fem.solve.linsolve.LinearSolver`).

    Parameters
    ----------
    indptr, indices : ndarray
        CSR structure of the (square, structurally symmetric) matrices to solve; each
        matrix passed to :meth:`solve` has exactly this structure.
    ordering : ndarray, optional
        Band ordering (new -> old) for the banded fallback.
    threads : int
        MKL threads for the PARDISO calls.
    cholesky_first : bool
        Try the banded Cholesky (``dpbtrf``) first and use PARDISO only for the
        tangents it cannot factor (and for the next ones, until one is definite
        again): on the structured mesh's narrow band a Cholesky is faster than
        PARDISO's ``L D L^T``, which is faster than the banded solvers' indefinite
        paths (``benchmarks/bench_sparse_direct.py``). ``name`` is then
        ``"banded+pardiso"``.
    """

    max_pins = 1  # "pinned": at most this many negative eigenvalues
    residual_tol = 1e-8  # largest relative residual of an indefinite/perturbed solve
    _analysed = False  # (a class default: __del__ of a half-built solver reads it)

    def __init__(self, indptr: np.ndarray, indices: np.ndarray,
                 ordering: np.ndarray | None = None, threads: int = 1,
                 cholesky_first: bool = False):
        self._lib = load_mkl()
        self.cholesky_first = bool(cholesky_first)
        self.name = "banded+pardiso" if cholesky_first else "pardiso"
        self._was_indefinite = False
        n = len(indptr) - 1
        rows = np.repeat(np.arange(n), np.diff(indptr))
        cols = np.asarray(indices)
        up = np.flatnonzero(cols >= rows)
        # upper triangle with every diagonal entry (PARDISO needs them), rows sorted
        diag_missing = np.setdiff1d(np.arange(n), rows[up][cols[up] == rows[up]])
        r = np.concatenate([rows[up], diag_missing])
        c = np.concatenate([cols[up], diag_missing])
        src = np.concatenate([up, np.full(len(diag_missing), -1)])
        order = np.lexsort((c, r))
        r, c, src = r[order], c[order], src[order]
        self.n = n
        self.nnz = len(indices)
        self._src = src
        self._complete = not len(diag_missing)
        self._ia = np.ascontiguousarray(np.searchsorted(r, np.arange(n + 1)), dtype=np.int32)
        self._ja = np.ascontiguousarray(c, dtype=np.int32)
        self._pt = np.zeros(64, dtype=np.int64)
        iparm = np.zeros(64, dtype=np.int32)
        iparm[0] = 1  # no solver defaults: the settings below
        iparm[1] = 2  # METIS nested dissection
        iparm[7] = 0  # iterative refinement: two steps where pivots were perturbed
        iparm[9] = 8  # perturb pivots below 1e-8 * norm
        iparm[10] = 0  # no scaling, no matching (the analysis then needs no values)
        iparm[12] = 0
        iparm[17] = -1  # report the factor's non-zeros
        iparm[20] = 1  # Bunch-Kaufman 1x1 and 2x2 pivots
        iparm[34] = 1  # zero-based indices
        self._iparm = iparm
        self.threads = int(threads)
        self._indptr, self._indices, self._ordering = indptr, indices, ordering
        self._fallback = None
        self._analysed = False
        self._factored = False
        self._a = None
        self.factor_time = 0.0
        self.solve_time = 0.0
        self.analysis_time = 0.0
        self.factorisations = 0
        self.indefinite = 0  # factorisations with a negative eigenvalue
        self.perturbed = 0  # factorisations with perturbed pivots
        self.fallbacks = 0  # solves handed to the banded solver
        self.cholesky = 0  # solves by the banded Cholesky (``cholesky_first``)
        self.negative = 0  # negative eigenvalues of the last factorisation
        self.pinned = self.lu = 0  # banded counters, for summaries

    def __del__(self):
        if self._analysed:
            with contextlib.suppress(Exception):
                self._call(-1, np.zeros(1), np.zeros(1))

    # -- PARDISO calls -----------------------------------------------------------
    def _call(self, phase: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        b = np.asfortranarray(b, dtype=np.float64)
        x = np.zeros_like(b)
        nrhs = 1 if b.ndim == 1 else b.shape[1]
        err = ctypes.c_int32(0)
        lib = self._lib
        prev = lib.MKL_Set_Num_Threads_Local(self.threads)
        try:
            lib.pardiso(self._pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
                        ctypes.byref(ctypes.c_int32(1)), ctypes.byref(ctypes.c_int32(1)),
                        ctypes.byref(ctypes.c_int32(-2)), ctypes.byref(ctypes.c_int32(phase)),
                        ctypes.byref(ctypes.c_int32(self.n)), a.ctypes.data_as(_F64),
                        self._ia.ctypes.data_as(_I32), self._ja.ctypes.data_as(_I32), None,
                        ctypes.byref(ctypes.c_int32(nrhs)), self._iparm.ctypes.data_as(_I32),
                        ctypes.byref(ctypes.c_int32(0)), b.ctypes.data_as(_F64),
                        x.ctypes.data_as(_F64), ctypes.byref(err))
        finally:
            lib.MKL_Set_Num_Threads_Local(prev)
        if err.value != 0:
            raise PardisoError(f"PARDISO phase {phase}: error {err.value}")
        return x

    def _upper(self, K: sp.csr_matrix) -> np.ndarray:
        if len(K.data) != self.nnz:
            raise ValueError(f"matrix has {len(K.data)} stored entries, the solver's "
                             f"pattern {self.nnz}")
        if self._complete:
            return np.ascontiguousarray(K.data[self._src])
        a = np.zeros(len(self._src))
        has = self._src >= 0
        a[has] = K.data[self._src[has]]
        return a

    @property
    def factor_nonzeros(self) -> int:
        """Non-zeros of the ``L`` factor (after the analysis)."""
        return int(self._iparm[17])

    def analyse(self, K: sp.csr_matrix) -> None:
        """Symbolic analysis (phase 11; called by the first solve)."""
        t0 = time.perf_counter()
        a = self._upper(K)
        self._call(11, a, np.zeros(self.n))
        self._analysed = True
        self.analysis_time += time.perf_counter() - t0
        self.factor_time += time.perf_counter() - t0

    def factor(self, K: sp.csr_matrix) -> bool:
        """Numeric factorisation (phase 22); False where PARDISO reports an error."""
        if not self._analysed:
            self.analyse(K)
        t0 = time.perf_counter()
        self._a = self._upper(K)
        self._factored = False
        try:
            self._call(22, self._a, np.zeros(self.n))
        except PardisoError:
            self.factor_time += time.perf_counter() - t0
            return False
        self._factored = True
        self.factorisations += 1
        self.negative = int(self._iparm[22])
        self.indefinite += self.negative > 0
        self.perturbed += int(self._iparm[13]) > 0
        self.factor_time += time.perf_counter() - t0
        return True

    # -- the LinearSolver interface ------------------------------------------------
    def setup(self, indptr: np.ndarray, indices: np.ndarray,
              ordering: np.ndarray | None = None) -> None:
        """Nothing to do: the pattern is given at construction."""

    def _banded(self):
        """The banded solver on the same pattern (Cholesky first, and the fallback)."""
        if self._fallback is None:
            from fem.solve.linsolve import LinearSolver

            self._fallback = LinearSolver("banded")
            self._fallback.setup(self._indptr, self._indices, self._ordering)
        return self._fallback

    def _timed(self, f, *args):
        """``f(*args)`` on the banded solver, its times added to this solver's."""
        band = self._banded()
        f0, s0 = band.factor_time, band.solve_time
        try:
            return f(*args)
        finally:
            self.factor_time += band.factor_time - f0
            self.solve_time += band.solve_time - s0

    @property
    def _cholesky_next(self) -> bool:
        """Whether the next solve tries the banded Cholesky first."""
        return self.cholesky_first and not self._was_indefinite

    def solve(self, K: sp.csr_matrix, b: np.ndarray,
              require: str = "any") -> np.ndarray | None:
        """Solve ``K x = b``; ``require`` as :meth:`fem.solve.linsolve.LinearSolver.solve`,
        answered from the inertia: ``"definite"`` None unless every pivot is positive
        and none perturbed, ``"pinned"`` None with more than ``max_pins`` negative
        eigenvalues. With ``cholesky_first`` the banded Cholesky is tried first (unless
        the last tangent was indefinite; always for ``"definite"``)."""
        if self.cholesky_first and (require == "definite" or not self._was_indefinite):
            x = self._timed(self._banded().solve, K, b, "definite")
            if x is not None:
                self._factored, self._was_indefinite = "banded", False
                self.cholesky += 1
                return x
            if require == "definite":
                self._factored = False
                return None
        if not self.factor(K):
            return self._fall_back(K, b, require)
        exact = int(self._iparm[13]) == 0
        self._was_indefinite = self.negative > 0 or not exact
        if require == "definite" and self._was_indefinite:
            return None
        if require == "pinned" and self.negative > self.max_pins:
            return None
        t0 = time.perf_counter()
        x = np.ascontiguousarray(self._call(33, self._a, b))
        self.solve_time += time.perf_counter() - t0
        if self._was_indefinite:  # check what pivoting in supernodes gave
            r = np.linalg.norm(K @ x - b)
            if not np.isfinite(r) or r > self.residual_tol * max(np.linalg.norm(b), 1e-300):
                return self._fall_back(K, b, require)
        return x

    def _fall_back(self, K, b, require):
        self.fallbacks += 1
        x = self._timed(self._banded().solve, K, b, require)
        self._factored = "banded"
        return x

    def resolve(self, b: np.ndarray) -> np.ndarray | None:
        """``A^-1 b`` with the last factorisation (None if there is none)."""
        if self._factored == "banded":
            return self._timed(self._fallback.resolve, b)
        if not self._factored:
            return None
        t0 = time.perf_counter()
        x = np.ascontiguousarray(self._call(33, self._a, b))
        self.solve_time += time.perf_counter() - t0
        return x

    def capacitance_pays(self, p: int) -> bool:
        """Whether the Woodbury terms should go by :meth:`capacitance`: where the next
        solve tries the banded Cholesky (its factor gives the capacitance by forward
        substitutions, :meth:`fem.solve.linsolve.LinearSolver.capacitance`); with PARDISO one
        solve with ``1 + p`` right-hand sides is cheapest (its forward substitution alone
        is not used here)."""
        return self._cholesky_next

    def capacitance(self, V: np.ndarray) -> np.ndarray | None:
        """``V^T A^-1 V`` from the banded Cholesky factor, if the last factorisation was
        one; else None (the caller solves for ``A^-1 V``)."""
        if self._factored != "banded":
            return None
        return self._timed(self._fallback.capacitance, V)
