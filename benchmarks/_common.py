"""What every benchmark prints: where and when it ran, and markdown table heads.

The benchmarks are scripts (``python benchmarks/bench_x.py``), so their own folder is on
``sys.path`` and they import this module as ``from _common import machine_line``.
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np
import scipy

__all__ = ["machine", "machine_line", "median_ms", "table_head"]


def machine() -> dict[str, str]:
    """Date (UTC), host, CPU, core count and library versions, for a results header."""
    import afmconfocal

    return {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "host": platform.node(),
            "cpu": platform.processor() or platform.machine(),
            "cores": str(os.cpu_count()),
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "unset"),
            "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "afmconfocal": afmconfocal.__version__}


def machine_line(name: str, *details: str) -> str:
    """``# name  date UTC, host, cpu, N cores, OMP_NUM_THREADS, versions; details``."""
    m = machine()
    line = (f"# {name}  {m['date']}, {m['host']}, {m['cpu']}, {m['cores']} cores, "
            f"OMP_NUM_THREADS={m['OMP_NUM_THREADS']}, python {m['python']}, numpy {m['numpy']}, "
            f"scipy {m['scipy']}, afmconfocal {m['afmconfocal']}")
    return line + ("; " + "; ".join(details) if details else "")


def median_ms(f, repeat: int) -> float:
    """Median wall time of ``repeat`` calls of ``f()``, in ms."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def table_head(*columns: str) -> str:
    """The two header lines of a markdown table with these column titles."""
    return "| " + " | ".join(columns) + " |\n" + "|---" * len(columns) + "|"
