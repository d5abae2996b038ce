"""Run small dense linear algebra on one BLAS thread.

The Prony fit makes thousands of tiny QR and NNLS calls; on a shared 2-core
machine a multithreaded OpenBLAS spends more time spinning up threads than
computing (measured: 20 s instead of 1.7 s for the 26-decade master curve).
:func:`single_blas_thread` uses ``threadpoolctl`` when it is installed and
otherwise the entry points of numpy's and scipy's bundled OpenBLAS; with neither it does
nothing.
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["single_blas_thread"]


def _bundled_openblas() -> list[tuple[ctypes.CDLL, str]]:
    """numpy's and scipy's bundled OpenBLAS libraries and their symbol suffix."""
    found = []
    for package in ("numpy", "scipy"):
        try:
            module = __import__(package)
            pattern = os.path.join(os.path.dirname(module.__file__), os.pardir,
                                   f"{package}.libs", "libscipy_openblas*")
            for path in glob.glob(pattern):
                lib = ctypes.CDLL(path)
                for suffix in ("64_", ""):
                    if hasattr(lib, f"scipy_openblas_set_num_threads{suffix}"):
                        found.append((lib, suffix))
                        break
        except (OSError, ImportError):
            continue
    return found


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Limit BLAS to one thread inside the ``with`` block."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        threadpool_limits = None
    if threadpool_limits is not None:
        with threadpool_limits(limits=1, user_api="blas"):
            yield
        return
    libs = _bundled_openblas()
    before = [int(getattr(lib, f"scipy_openblas_get_num_threads{sfx}")()) for lib, sfx in libs]
    for lib, sfx in libs:
        getattr(lib, f"scipy_openblas_set_num_threads{sfx}")(1)
    try:
        yield
    finally:
        for (lib, sfx), n in zip(libs, before, strict=True):
            getattr(lib, f"scipy_openblas_set_num_threads{sfx}")(n)
