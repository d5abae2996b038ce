"""Sparse direct solvers: banded Cholesky/LU (LAPACK), SuperLU (scipy); the factory that
also gives the optional PARDISO (:mod:`fem.solve.pardiso`).

The structured substrate mesh numbered column by column has a narrow band (about
2 (n_y + 1) DOFs), so LAPACK's banded Cholesky (``dpbtrf``) factors the tangent several
times faster than SuperLU. Any other mesh falls back to a reverse Cuthill-McKee
ordering or SuperLU.

Indefinite tangents (past a crease instability the substrate's tangent has one or a few
negative eigenvalues localised at the fold) are *pinned*: where ``dpbtrf`` meets a
pivot that is not positive, that unknown's diagonal is raised by ``pin_factor`` times
itself and the factorisation repeated; the pins ``E`` are then undone exactly by the
Woodbury identity, ``A^-1 b = B^-1 b + Z (E^-1 - U^T Z)^-1 Z^T b`` with
``B = A + U E U^T`` and ``Z = B^-1 U`` (one extra back-substitution per pin). A tangent
that needs more than ``max_pins`` pins (many negative modes, or a smooth one that no
single pin removes) is factored as a block tridiagonal matrix, ``A = L D L^T`` with
band-wide diagonal blocks: each Schur complement ``S_k`` by Cholesky where it is positive
definite, by LU with partial pivoting within the block where not (Sylvester: ``A`` is
positive definite iff every ``S_k`` is). That costs about two banded Cholesky
factorisations, against 3-6 for banded LU with partial pivoting (``dgbsv``), which stays
the fallback where the block factorisation has no pivoting to rely on (a singular
block, or a relative residual above ``block_residual``). Once a tangent needed it, the
next ones go to the block factorisation straight away (the tangents of a fold's creep
stay indefinite for many iterations) until one is positive definite again.

The banded solver keeps its last factorisation: :meth:`LinearSolver.resolve` solves
another right-hand side with it, and :meth:`LinearSolver.capacitance` gives
``V^T A^-1 V`` for a few columns ``V`` that vanish before some row ``r0`` of the band
order (self-contact pairs, :mod:`fem.solve.lowrank`) from forward substitutions alone, which
start at ``r0``: with ``A = U^T U``, ``V^T A^-1 V = W^T W``, ``U^T W = V``, ``W`` zero before
``r0``; with the block ``L D L^T``, ``sum_k Z_k^T D_k^-1 Z_k`` over the blocks from ``r0``'s
on. That costs a fraction of the ``p`` full solves of ``A^-1 V``.
"""

from __future__ import annotations

import contextlib
import ctypes
import re
import time
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg.lapack import (
    dgbtrf,
    dgbtrs,
    dgetrf,
    dgetrs,
    dpbtrf,
    dpbtrs,
    dpotrf,
    dtbtrs,
    dtrtrs,
)
from scipy.sparse.csgraph import reverse_cuthill_mckee

__all__ = ["LinearBackend", "LinearSolver", "single_threaded_blas"]


_CONTROLS: list | None = None


def _openblas_thread_controls() -> list[tuple]:
    """(get, set) functions of the OpenBLAS builds loaded in this process (Linux only)."""
    try:
        maps = open("/proc/self/maps").read()
    except OSError:
        return []
    controls = []
    for lib in sorted(set(re.findall(r"(/\S*openblas\S*\.so\S*)", maps))):
        try:
            dll = ctypes.CDLL(lib)
        except OSError:
            continue
        for suffix in ("", "64_"):
            for prefix in ("scipy_openblas", "openblas"):
                get = getattr(dll, f"{prefix}_get_num_threads{suffix}", None)
                set_ = getattr(dll, f"{prefix}_set_num_threads{suffix}", None)
                if get is not None and set_ is not None:
                    controls.append((get, set_))
    return controls


@contextlib.contextmanager
def single_threaded_blas():
    """Run LAPACK single-threaded: the banded factorisations are dominated by small
    blocks, where OpenBLAS threads on a shared 2-core machine cost up to 6x."""
    global _CONTROLS
    if _CONTROLS is None:
        _CONTROLS = _openblas_thread_controls()
    controls = _CONTROLS
    previous = [get() for get, _ in controls]
    for _, set_ in controls:
        set_(1)
    try:
        yield
    finally:
        for (_, set_), n in zip(controls, previous, strict=True):
            set_(n)


class LinearBackend:
    """Interface of a linear-solver back end: everything a model calls on one.

    A back end is set up for one CSR pattern and factors and solves matrices of it
    (:meth:`solve`). The optional low-rank services of :mod:`fem.solve.lowrank` default
    to "not offered": :meth:`resolve` and :meth:`capacitance` return None (the caller
    solves with ``1 + p`` right-hand sides instead) and :meth:`capacitance_pays` is False.

    Attributes
    ----------
    name : str
        The back end's name (reported in summaries).
    threads : int
        Threads of its factorisations (1: single-threaded).
    factor_time, solve_time : float
        Accumulated wall times in s.
    """

    name = "backend"
    threads = 1
    factor_time = 0.0
    solve_time = 0.0

    def solve(self, K: sp.csr_matrix, b: np.ndarray,
              require: str = "any") -> np.ndarray | None:
        """``K^-1 b`` (``b`` one or more columns); ``require`` is ``"any"``,
        ``"pinned"`` or ``"definite"`` (None where the matrix is not as required and the
        back end can tell, see :meth:`LinearSolver.solve`)."""
        raise NotImplementedError

    def resolve(self, b: np.ndarray) -> np.ndarray | None:
        """``A^-1 b`` with the last factorisation; default None (not kept)."""
        return None

    def capacitance_pays(self, p: int) -> bool:
        """Whether the next solve with ``p`` low-rank columns should go by
        :meth:`capacitance`; default False (one ``1 + p``-column solve)."""
        return False

    def capacitance(self, V: np.ndarray) -> np.ndarray | None:
        """``V^T A^-1 V`` with the last factorisation; default None (not offered)."""
        return None


class LinearSolver(LinearBackend):
    """Banded or SuperLU factor-and-solve with timing (PARDISO: :mod:`fem.solve.backends`).

    Parameters
    ----------
    name : {"auto", "banded", "superlu"}
        ``auto`` picks the banded solver when the ordered band is narrow (set in
        :meth:`setup`), else SuperLU.

    Notes
    -----
    SuperLU uses ``permc_spec="MMD_AT_PLUS_A"`` with ``SymmetricMode`` and no partial
    pivoting (the tangents are symmetric); if that factorisation fails or gives a
    non-finite solution it is repeated with threshold pivoting.
    """

    max_pins = 1  # pinned unknowns before a banded factorisation falls back to LU
    pin_factor = 1e3  # a pin adds this times the unknown's diagonal
    indefinite_method = "block"  # "block" (block LDL^T, LU fallback) or "lu" (banded LU)
    block_residual = 1e-8  # largest relative residual of a block LDL^T solve
    block_capacitance = 16  # fewest columns for a capacitance with the block L D L^T

    def __init__(self, name: str = "auto"):
        if name not in ("auto", "banded", "superlu"):
            raise ValueError(f"unknown linear solver {name!r} for LinearSolver (PARDISO: "
                             "solver_factory('pardiso'))")
        self.name = name
        self.factor_time = 0.0
        self.solve_time = 0.0
        self.indefinite = 0  # banded factorisations of indefinite matrices (block or LU)
        self.pinned = 0  # banded Cholesky factorisations completed by pinning
        self.lu = 0  # banded LU factorisations (``indefinite_method`` "lu", or fallbacks)
        self._was_indefinite = False
        self._band = None
        self._last = None  # (solve, capacitance) of the last banded factorisation

    def setup(self, indptr: np.ndarray, indices: np.ndarray,
              ordering: np.ndarray | None = None) -> None:
        """Precompute the band layout of a fixed CSR structure.

        Parameters
        ----------
        indptr, indices : ndarray
            CSR structure of the (square, structurally symmetric) matrices to solve.
        ordering : ndarray, optional
            Permutation of the unknowns (new -> old); reverse Cuthill-McKee if None.
        """
        n = len(indptr) - 1
        if self.name not in ("auto", "banded"):
            return
        if ordering is None:
            pattern = sp.csr_matrix((np.ones(len(indices)), indices, indptr), shape=(n, n))
            ordering = reverse_cuthill_mckee(pattern, symmetric_mode=True)
        ordering = np.asarray(ordering)
        inv = np.empty(n, dtype=np.int64)
        inv[ordering] = np.arange(n)
        rows = inv[np.repeat(np.arange(n), np.diff(indptr))]
        cols = inv[indices]
        w = int(np.abs(rows - cols).max()) if len(rows) else 0
        if self.name == "auto":
            self.name = "banded" if w * w < 50 * max(len(indices), 1) else "superlu"
            if self.name != "banded":
                return
        up = cols >= rows
        bs = max(w, 1)  # block size: the band, so that the blocks are tridiagonal
        bi, bj = rows // bs, cols // bs
        flat = (bi * bs + rows % bs) * bs + cols % bs
        diag, off = np.flatnonzero(bi == bj), np.flatnonzero(bj == bi + 1)
        self._band = {"n": n, "w": w, "perm": ordering, "inv": inv, "up": up,
                      "chol": (w + rows[up] - cols[up], cols[up]),
                      # the same positions in the Fortran-ordered (w + 1) x n band, flat
                      "chol_flat": cols[up] * (w + 1) + (w + rows[up] - cols[up]),
                      "lu": (w + rows - cols, cols),
                      "blocks": {"bs": bs, "nb": -(-n // bs), "diag": (diag, flat[diag]),
                                 "off": (off, flat[off])}}

    def solve(self, K: sp.csr_matrix, b: np.ndarray,
              require: str = "any") -> np.ndarray | None:
        """Solve ``K x = b``; factorisation and solve times are accumulated.

        ``require``: ``"any"`` (pinned Cholesky, else banded LU), ``"pinned"`` (None
        where the pinned Cholesky does not do) or ``"definite"`` (plain Cholesky, None
        when ``K`` is not positive definite). Only the banded solver can tell; the
        other back ends solve anyway.
        """
        if self.name == "auto":
            self.name = "superlu"
        if self.name == "banded":
            return self._solve_banded(K, b, require)
        t0 = time.perf_counter()
        Kc = K.tocsc()
        try:
            lu = spla.splu(Kc, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError:
            lu = None
        t1 = time.perf_counter()
        x = lu.solve(b) if lu is not None else None
        if x is None or not np.all(np.isfinite(x)):
            t1 = time.perf_counter()
            lu = spla.splu(Kc, permc_spec="MMD_AT_PLUS_A")
            x = lu.solve(b)
        t2 = time.perf_counter()
        self.factor_time += t1 - t0
        self.solve_time += t2 - t1
        return x

    def resolve(self, b: np.ndarray) -> np.ndarray | None:
        """``A^-1 b`` with the last banded factorisation (None if there is none); the
        time counts as solve time."""
        last = self._last
        if last is None:
            return None
        t0 = time.perf_counter()
        perm = self._band["perm"]
        with single_threaded_blas():
            y = last[0](b[perm])
        x = np.empty_like(y)
        x[perm] = y
        self.solve_time += time.perf_counter() - t0
        return x

    def capacitance_pays(self, p: int) -> bool:
        """Whether the next solve with ``p`` low-rank columns should go by
        :meth:`capacitance` rather than by one ``1 + p``-column solve: always for the
        banded solver, except where the matrix goes straight to the block ``L D L^T`` and
        ``p < block_capacitance`` (its ``p``-column solves are level-3 BLAS, while each
        extra sweep over the blocks costs a Python loop)."""
        return self.name == "banded" and not (self._block_next and p < self.block_capacitance)

    @property
    def _block_next(self) -> bool:
        """Whether the next banded solve (``require="any"``) skips the Cholesky and goes
        straight to the block ``L D L^T`` (the last tangent was indefinite)."""
        return self._was_indefinite and self.indefinite_method == "block"

    def capacitance(self, V: np.ndarray) -> np.ndarray | None:
        """``V^T A^-1 V`` (``V`` dense, n x p) with the last banded factorisation by
        forward substitutions from ``V``'s first non-zero row in the band order (see the
        module notes); None where the factorisation offers none (LU, pins)."""
        last = self._last
        if last is None or last[1] is None:
            return None
        t0 = time.perf_counter()
        Vp = V[self._band["perm"]]
        nz = np.flatnonzero(np.any(Vp != 0, axis=1))
        with single_threaded_blas():
            C = last[1](Vp, int(nz[0]) if len(nz) else len(Vp))
        self.solve_time += time.perf_counter() - t0
        return C

    def _solve_banded(self, K: sp.csr_matrix, b: np.ndarray,
                      require: str = "any") -> np.ndarray | None:
        band = self._band
        if band is None:
            self.setup(K.indptr, K.indices)
            band = self._band
        n, w, perm = band["n"], band["w"], band["perm"]
        t0 = time.perf_counter()
        self._last = None  # set again by a factorisation that can be kept
        bp = b[perm]
        skip_cholesky = self._block_next and require == "any"

        def upper_band():
            """The upper band for ``dpbtrf``, in Fortran order: factored in place, no
            transposed copy of the ``(w + 1) x n`` array."""
            abT = np.zeros((n, w + 1))
            abT.ravel()[band["chol_flat"]] = K.data[band["up"]]
            return abT.T

        if not skip_cholesky:
            ab = upper_band()
        if require == "definite":
            with single_threaded_blas():
                c, info = dpbtrf(ab, lower=0, overwrite_ab=1)
                y = dpbtrs(c, bp, lower=0)[0] if info == 0 else None
            self.factor_time += time.perf_counter() - t0
            if y is None:
                return None
            self._keep_cholesky(c)
            x = np.empty_like(y)
            x[perm] = y
            return x
        with single_threaded_blas():
            y = None
            if not skip_cholesky:
                y = self._pinned_cholesky(ab, bp, upper_band)  # back-substitutions: factor time
                self._was_indefinite = False
            t1 = time.perf_counter()
            if y is None and require == "pinned":
                self.factor_time += time.perf_counter() - t0
                return None
            if y is None and self.indefinite_method == "block":
                y, definite = self._block_ldl(K, bp)
                self._was_indefinite = not definite
                self.indefinite += y is not None and not definite  # else LU counts it
                t1 = time.perf_counter()
            if y is None:  # banded LU with partial pivoting
                self.indefinite += 1
                self.lu += 1
                self._was_indefinite = True
                # dgbtrf's layout (w more rows for fill), in Fortran order: factored in place
                full = np.zeros((n, 3 * w + 1)).T
                full[w:][band["lu"]] = K.data
                lu, piv, info = dgbtrf(full, w, w, overwrite_ab=1)
                if info < 0:
                    raise ValueError(f"dgbtrf: illegal argument {-info}")
                if info > 0:  # exactly singular: no solution (the caller cuts back)
                    y = np.full_like(bp, np.nan)
                else:
                    y = dgbtrs(lu, w, w, bp, piv)[0]
                    self._last = (lambda z: dgbtrs(lu, w, w, z, piv)[0], None)
                t1 = time.perf_counter()
        x = np.empty_like(y)
        x[perm] = y
        self.factor_time += t1 - t0
        self.solve_time += time.perf_counter() - t1
        return x

    def _block_ldl(self, K: sp.csr_matrix, b: np.ndarray) -> tuple[np.ndarray | None, bool]:
        """Solve the permuted system by the block tridiagonal ``L D L^T`` factorisation
        (see the module notes); ``b`` is permuted. Returns ``(y, definite)``, ``y`` None
        where the factorisation is not to be trusted (the caller uses LU)."""
        band = self._band
        n, perm, blk = band["n"], band["perm"], band["blocks"]
        bs, nb = blk["bs"], blk["nb"]
        D = np.zeros(nb * bs * bs)
        C = np.zeros(nb * bs * bs)
        D[blk["diag"][1]] = K.data[blk["diag"][0]]
        C[blk["off"][1]] = K.data[blk["off"][0]]
        D, C = D.reshape(nb, bs, bs), C.reshape(nb, bs, bs)
        pad = nb * bs - n
        if pad:
            D[-1, bs - pad:, bs - pad:] = np.eye(pad)
        # C_k couples block k to k + 1; X_k = U_k^-T C_k where S_k = U_k^T U_k, else
        # S_k^-1 C_k (an LU block)
        factors, X, definite = [], np.empty_like(C), True
        S = D[0]
        for k in range(nb):
            U, info = dpotrf(S, lower=0, clean=1)
            if info == 0:
                factors.append((U, None))
                if k + 1 < nb:
                    X[k] = dtrtrs(U, C[k], lower=0, trans=1)[0]
                    S = D[k + 1] - X[k].T @ X[k]
                continue
            definite = False
            lu, piv, info = dgetrf(S)
            if info != 0:
                return None, False
            factors.append((lu, piv))
            if k + 1 < nb:
                X[k] = dgetrs(lu, piv, C[k])[0]
                S = D[k + 1] - C[k].T @ X[k]

        def forward(b, k0=0):
            """``z`` (block rows of ``L^-1 b``) and ``y`` (``D^-1 z``, for a Cholesky
            block its half ``U_k^-T z_k``) from block ``k0`` on (``b`` zero before)."""
            z = np.zeros((nb * bs,) + b.shape[1:])
            z[:n] = b
            z = z.reshape((nb, bs) + b.shape[1:])
            y = np.zeros_like(z)
            for k in range(k0, nb):
                f, piv = factors[k]
                if piv is None:
                    y[k] = dtrtrs(f, z[k], lower=0, trans=1)[0]
                    if k + 1 < nb:
                        z[k + 1] -= X[k].T @ y[k]
                else:
                    y[k] = dgetrs(f, piv, z[k])[0]
                    if k + 1 < nb:
                        z[k + 1] -= X[k].T @ z[k]
            return z, y

        def solve(b):
            _, y = forward(b)
            for k in range(nb - 1, -1, -1):  # backward: L^T x = y
                f, piv = factors[k]
                rhs = y[k] if k + 1 == nb else y[k] - X[k] @ y[k + 1]
                y[k] = dtrtrs(f, rhs, lower=0)[0] if piv is None else rhs
            return y.reshape((nb * bs,) + b.shape[1:])[:n]

        def capacitance(V, r0):
            k0 = min(r0 // bs, nb - 1)
            z, y = forward(V, k0)
            C = np.zeros((V.shape[1], V.shape[1]))
            for k in range(k0, nb):  # b^T A^-1 b = sum_k z_k^T D_k^-1 z_k
                C += (y[k].T @ y[k]) if factors[k][1] is None else (z[k].T @ y[k])
            return 0.5 * (C + C.T)

        y = solve(b)
        if not definite:  # no pivoting across blocks: check the answer
            x = np.empty_like(y)
            x[perm] = y
            r = np.linalg.norm(K @ x - b[band["inv"]])
            if not np.isfinite(r) or r > self.block_residual * np.linalg.norm(b):
                return None, False
        self._last = (solve, capacitance)
        return y, definite

    def _keep_cholesky(self, c: np.ndarray) -> None:
        """Keep the upper banded Cholesky factor ``c`` (``A = U^T U``) for
        :meth:`resolve` and :meth:`capacitance`."""

        def capacitance(V, r0):
            W = dtbtrs(c[:, r0:], V[r0:], uplo="U", trans="T")[0]  # U^T W = V
            return W.T @ W

        self._last = (lambda z: dpbtrs(c, z, lower=0)[0], capacitance)

    def _pinned_cholesky(self, ab: np.ndarray, b: np.ndarray,
                         remake: Callable[[], np.ndarray] | None = None) -> np.ndarray | None:
        """Solve with the upper banded matrix ``ab`` by Cholesky; where a pivot is not
        positive, pin that unknown (add ``pin_factor`` times its diagonal) and factor
        again, then undo the pins exactly by the Woodbury identity. Returns None after
        ``max_pins`` pins (the caller falls back to LU).

        With ``remake`` (a function giving ``ab`` anew) ``ab`` is factored in place and
        remade for a pinned factorisation; without it ``ab`` is left as it was."""
        w = ab.shape[0] - 1
        diagonal = ab[w].copy()
        c, info = dpbtrf(ab, lower=0, overwrite_ab=int(remake is not None))
        if info < 0:
            raise ValueError(f"dpbtrf: illegal argument {-info}")
        pins: list[int] = []
        shifts: list[float] = []
        while info > 0:
            if len(pins) == self.max_pins:
                return None
            k = info - 1
            if k in pins:
                return None
            pins.append(k)
            shifts.append(self.pin_factor * max(abs(diagonal[k]), 1e-300))
            ab_p = remake() if remake is not None else ab.copy()
            ab_p[w, pins] += shifts
            c, info = dpbtrf(ab_p, lower=0, overwrite_ab=1)
        y, _ = dpbtrs(c, b, lower=0)
        if not pins:
            self._keep_cholesky(c)
            return y
        self.pinned += 1
        idx = np.asarray(pins)
        m = len(pins)
        U = np.zeros((len(b), m))
        U[idx, np.arange(m)] = 1.0
        Z, _ = dpbtrs(c, U, lower=0)  # B^-1 U with B = A + U E U^T
        # A^-1 b = B^-1 b + Z (E^-1 - U^T Z)^-1 Z^T b
        M = np.diag(1.0 / np.asarray(shifts)) - Z[idx, :]
        try:
            x = y + Z @ np.linalg.solve(M, y[idx])
        except np.linalg.LinAlgError:
            return None

        def solve(z):
            yz = dpbtrs(c, z, lower=0)[0]
            return yz + Z @ np.linalg.solve(M, yz[idx])

        self._last = (solve, None)
        return x
