"""A process pool that stops at once when its block raises (Ctrl-C included).

``concurrent.futures.ProcessPoolExecutor`` used as a context manager waits, on an
exception, for every queued task to run: after Ctrl-C a sweep would go on for hours.
:func:`process_pool` instead cancels what has not started and terminates the workers;
what a killed worker leaves (a scene's temporary folder) is cleaned by the next run.
"""

from __future__ import annotations

from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

__all__ = ["process_pool"]


@contextmanager
def process_pool(jobs: int) -> Iterator[ProcessPoolExecutor]:
    """A ``ProcessPoolExecutor(max_workers=jobs)`` shut down on exit; on an exception
    (``KeyboardInterrupt`` included) pending tasks are cancelled and workers terminated."""
    pool = ProcessPoolExecutor(max_workers=jobs)
    try:
        yield pool
    except BaseException:
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=10)
        raise
    pool.shutdown(wait=True)
