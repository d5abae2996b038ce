"""The linear-solver back ends of fem and the factory that builds one for a CSR pattern.

A model is given a factory (:func:`solver_factory`), not a name: the banded / SuperLU solver
(:class:`fem.solve.linsolve.LinearSolver`) or MKL PARDISO
(:class:`fem.solve.pardiso.PardisoSolver`, the ``pardiso`` extra), or both (banded Cholesky
first, PARDISO for indefinite tangents).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable

import numpy as np

from fem.solve.linsolve import LinearSolver

__all__ = ["BACKENDS", "available_solvers", "solver_factory"]


def available_solvers() -> list[str]:
    """Names of the usable back ends (``pardiso`` needs the extra ``afmconfocal[pardiso]``)."""
    names = ["banded", "superlu"]
    if importlib.util.find_spec("pypardiso") is not None:
        names.append("pardiso")
    return names


BACKENDS = ("auto", "banded", "superlu", "pardiso", "banded+pardiso")


def solver_factory(name: str = "auto", threads: int = 1) -> Callable[..., object]:
    """The factory of a linear solver for a fixed CSR pattern.

    Parameters
    ----------
    name : {"auto", "banded", "superlu", "pardiso", "banded+pardiso"}
        ``pardiso``: :class:`fem.solve.pardiso.PardisoSolver` (symmetric indefinite, analysed
        once per pattern, the banded solver as its fallback) for every tangent;
        ``banded+pardiso``: the banded Cholesky for definite tangents and PARDISO for
        the others (``cholesky_first``); ``banded`` or ``superlu``:
        :class:`fem.solve.linsolve.LinearSolver`;
        ``auto``: where pypardiso is installed ``banded+pardiso`` when the ordered band
        is narrow, else ``pardiso``; without it the banded solver when the band is
        narrow, else SuperLU.
    threads : int
        MKL threads for PARDISO (the banded solver and SuperLU run single-threaded).

    Returns
    -------
    callable
        ``factory(indptr, indices, ordering=None)`` -> a set-up solver with ``solve``,
        ``resolve``, ``capacitance``, ``capacitance_pays``, ``factor_time``,
        ``solve_time`` and ``name``; ``factory.name`` is ``name``.
    """
    if name not in BACKENDS:
        raise ValueError(f"unknown linear solver {name!r} (one of {', '.join(BACKENDS)})")
    have_pardiso = "pardiso" in available_solvers()
    if "pardiso" in name and not have_pardiso:
        raise ImportError("pypardiso is not installed (pip install 'afmconfocal[pardiso]')")

    def factory(indptr: np.ndarray, indices: np.ndarray,
                ordering: np.ndarray | None = None):
        base = LinearSolver("banded" if name in ("pardiso", "banded+pardiso") else name)
        if name in ("banded", "superlu") or (name == "auto" and not have_pardiso):
            base.setup(indptr, indices, ordering)
            return base
        from fem.solve.pardiso import PardisoSolver

        first = name == "banded+pardiso"
        if name == "auto":  # is the band narrow?
            base.setup(indptr, indices, ordering)
            first = base.name == "banded"
        par = PardisoSolver(indptr, indices, ordering, threads=threads, cholesky_first=first)
        if first:
            if base._band is None:
                base.setup(indptr, indices, ordering)
            par._fallback = base  # the banded solver: Cholesky first, and the fallback
        return par

    factory.name = name
    return factory
