"""Lateral tests and the friction-loop calibration they need.

- :mod:`.analysis`: F_L(x) of a lateral test, its peak, drops, plateau and stick-slip;
- :mod:`.calibration`: the lateral factor α (N/V) from friction loops on a reference pair;
- :mod:`.plot`: their figures (matplotlib, imported only when called).
"""

from afmconfocal.lateral.analysis import (
    STAGE_CHANNELS,
    Drop,
    LateralRecord,
    LateralResult,
    analyse_lateral,
    analyse_lateral_arrays,
    is_lateral_curve,
    lateral_record,
    lateral_segment,
)
from afmconfocal.lateral.calibration import (
    CalibrationWarning,
    LateralCalibration,
    calibrate_from_files,
    fit_lateral_calibration,
    loop_halfwidth,
    loops_from_curve,
)

__all__ = ["STAGE_CHANNELS", "CalibrationWarning", "Drop", "LateralCalibration", "LateralRecord",
           "LateralResult", "analyse_lateral", "analyse_lateral_arrays", "calibrate_from_files",
           "fit_lateral_calibration", "is_lateral_curve", "lateral_record", "lateral_segment",
           "loop_halfwidth", "loops_from_curve"]
