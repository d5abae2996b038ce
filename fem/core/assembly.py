"""Sparse assembly with a precomputed pattern, reduced to the free DOFs.

All items declare the DOF pairs of their tangent values once; the pattern keeps the
free-free pairs, builds the CSR structure with one ``np.unique`` and a slot map, so
each Newton iteration only runs ``np.bincount`` on the concatenated values: the values
of fixed DOFs go to one extra slot past the end (dropped), so no mask copies them first.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

__all__ = ["SparsePattern"]


class SparsePattern:
    """CSR structure of the reduced (free-DOF) tangent.

    Parameters
    ----------
    n_dofs : int
        Number of global DOFs.
    free : (n_dofs,) ndarray of bool
        Mask of unconstrained DOFs.
    blocks : sequence of (rows, cols)
        Global DOF pairs per item, in the order the item returns its values.
    """

    def __init__(
        self, n_dofs: int, free: np.ndarray, blocks: Sequence[tuple[np.ndarray, np.ndarray]]
    ):
        t0 = time.perf_counter()
        self.n_dofs = n_dofs
        self.free = np.asarray(free, dtype=bool)
        self.free_dofs = np.flatnonzero(self.free)
        nf = len(self.free_dofs)
        reduced = np.full(n_dofs, -1, dtype=np.int64)
        reduced[self.free_dofs] = np.arange(nf)
        #: reduced index of each global DOF (-1: fixed)
        self.reduced = reduced
        self.sizes = [len(r) for r, _ in blocks]
        rows = reduced[np.concatenate([r for r, _ in blocks])]
        cols = reduced[np.concatenate([c for _, c in blocks])]
        self.keep = (rows >= 0) & (cols >= 0)
        keys = rows[self.keep] * nf + cols[self.keep]
        uniq, self.slot = np.unique(keys, return_inverse=True)
        self.nnz = len(uniq)
        # every value's slot, those of fixed DOFs in the extra slot nnz (intp: bincount's own
        # index type, no conversion per call)
        self._slot_all = np.full(len(rows), self.nnz, dtype=np.intp)
        self._slot_all[self.keep] = self.slot
        self.indices = (uniq % nf).astype(np.int32)
        counts = np.bincount(uniq // nf, minlength=nf)
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self.shape = (nf, nf)
        rows_csr = np.repeat(np.arange(nf), counts)
        # CSR positions of the diagonal (every free DOF has one: the solid's block)
        self.diagonal = np.flatnonzero(self.indices == rows_csr)
        self.setup_time = time.perf_counter() - t0

    def matrix(self, values: Sequence[np.ndarray]) -> sp.csr_matrix:
        """Reduced CSR tangent from the items' values (same order as ``blocks``)."""
        v = np.concatenate(values)
        data = np.bincount(self._slot_all, v, minlength=self.nnz + 1)[:self.nnz]
        return sp.csr_matrix((data, self.indices, self.indptr), shape=self.shape)
