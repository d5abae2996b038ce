"""Fit the cohesive interface (σ_max, δ_f) of the simulation to the measurement.

The misfit between analysed lateral tests (F_L(x) to the peak, F_peak, x_peak, the fold
outcome and size at the peak from the confocal stack) and simulated scenes, with the
pull-off's W_ad = σ_max δ_f / 2 as a constraint (:mod:`.objective`); a surrogate-assisted
search in (log σ_max, log δ_f) whose every evaluation is a scene in the store
(:mod:`.search`); the best interface with its confidence region and what the data do not
identify (:mod:`.result`); figures and the report section (:mod:`.plot`,
:mod:`.report_section`). :mod:`.standin` is a cheap analytic stand-in for fem.
"""

from afmconfocal.fit.config import FIT_RULES, FitConfig, fit_config
from afmconfocal.fit.measurement import (
    LateralMeasurement,
    Measurements,
    PullOff,
    load_measurements,
    measurements_from_batch,
)
from afmconfocal.fit.result import RESULT_SCHEMA, FitResult
from afmconfocal.fit.run import fit_interface
from afmconfocal.fit.step import fit_measurements

__all__ = ["FitConfig", "fit_config", "FIT_RULES", "LateralMeasurement", "Measurements",
           "PullOff", "load_measurements", "measurements_from_batch", "FitResult",
           "RESULT_SCHEMA", "fit_interface", "fit_measurements"]
