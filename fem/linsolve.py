"""Sparse direct solvers: SuperLU (scipy) with a symmetric ordering, optional PARDISO."""

from __future__ import annotations

import importlib.util
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["LinearSolver", "available_solvers"]


def available_solvers() -> list[str]:
    """Names of the usable back ends (``pardiso`` needs the extra ``afmconfocal[pardiso]``)."""
    names = ["superlu"]
    if importlib.util.find_spec("pypardiso") is not None:
        names.append("pardiso")
    return names


class LinearSolver:
    """Factor-and-solve wrapper with timing.

    Parameters
    ----------
    name : {"auto", "superlu", "pardiso"}
        ``auto`` picks PARDISO when installed, else SuperLU.

    Notes
    -----
    SuperLU uses ``permc_spec="MMD_AT_PLUS_A"`` with ``SymmetricMode`` and no partial
    pivoting (the tangents are symmetric); if that factorisation fails or gives a
    non-finite solution it is repeated with threshold pivoting.
    """

    def __init__(self, name: str = "auto"):
        if name == "auto":
            name = "pardiso" if "pardiso" in available_solvers() else "superlu"
        if name not in ("superlu", "pardiso"):
            raise ValueError(f"unknown linear solver {name!r}")
        if name == "pardiso" and "pardiso" not in available_solvers():
            raise ImportError("pypardiso is not installed (pip install 'afmconfocal[pardiso]')")
        self.name = name
        self.factor_time = 0.0
        self.solve_time = 0.0
        self._pardiso = None

    def solve(self, K: sp.csr_matrix, b: np.ndarray) -> np.ndarray:
        """Solve ``K x = b``; factorisation and solve times are accumulated."""
        if self.name == "pardiso":
            return self._solve_pardiso(K, b)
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

    def _solve_pardiso(self, K: sp.csr_matrix, b: np.ndarray) -> np.ndarray:
        import pypardiso

        if self._pardiso is None:
            self._pardiso = pypardiso.PyPardisoSolver(mtype=11)
        t0 = time.perf_counter()
        self._pardiso.factorize(K)
        t1 = time.perf_counter()
        x = self._pardiso.solve(K, b)
        self.factor_time += t1 - t0
        self.solve_time += time.perf_counter() - t1
        return np.asarray(x)
