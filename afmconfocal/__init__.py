"""afmconfocal: colloidal-probe AFM and confocal analysis of soft contact and friction.

Data flows one way: files → :mod:`afmconfocal.io` loaders → typed records →
analysis → tables → reports. SI units everywhere inside (m, N, Pa, s).
"""

from __future__ import annotations

__version__ = "0.1.0"

from afmconfocal.io import load  # noqa: E402

__all__ = ["__version__", "load"]
