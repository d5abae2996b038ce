"""Rheology: read G'(ω), G''(ω) / G(t) tables and fit non-negative Prony series.

Modules: :mod:`~afmconfocal.rheology.tables` (readers, SI inside),
:mod:`~afmconfocal.rheology.prony` (G(t), G'(ω), G''(ω)),
:mod:`~afmconfocal.rheology.varpro` and :mod:`~afmconfocal.rheology.fit`
(variable-projection fit, :class:`PronyFit`), :mod:`~afmconfocal.rheology.diagnostics`
(covariance, bands, warnings), :mod:`~afmconfocal.rheology.export` (JSON, CSV,
Abaqus) and :mod:`~afmconfocal.rheology.plot` (matplotlib, imported lazily).

Example::

    from afmconfocal.rheology import read_rheology, fit_prony
    from afmconfocal.rheology.export import write_json, load_material

    fit = fit_prony(read_rheology("sweep.csv"))        # N by BIC
    write_json(fit, "fit.json")                         # result and material file
    series = load_material("fit.json")                  # what fem reads

Material file (``fit.json``, schema ``afmconfocal.prony/1``, SI units): ``G_inf_Pa``,
``G0_Pa``, ``n_modes``, ``modes`` (list of ``{"G_Pa", "tau_s", "g"}`` sorted by τ,
``g = G/G0``), ``sum_g``, ``modulus`` ("G" or "E"), ``units``; then fit statistics
(``rms_rel_storage``, ``rms_rel_loss``, ``fit``), ``warnings``, ``covariance``,
``data`` and ``provenance``. Full table in :mod:`afmconfocal.rheology.export`.
"""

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
