"""Rheology: read G'(ω), G''(ω) / G(t) tables and fit non-negative Prony series."""

from afmconfocal.rheology.fit import PronyFit, PronyFitError, fit_prony
from afmconfocal.rheology.prony import SYLGARD60, PronySeries
from afmconfocal.rheology.tables import (
    FrequencySweep,
    RelaxationData,
    RheologyTableError,
    read_rheology,
)

__all__ = [
    "FrequencySweep",
    "RelaxationData",
    "RheologyTableError",
    "read_rheology",
    "PronySeries",
    "SYLGARD60",
    "PronyFit",
    "PronyFitError",
    "fit_prony",
]
