"""Confocal x-z(-t) analysis: sphere, indentation depth, surface, folds, sync with forces.

Numerical modules only (no plotting): :mod:`.axial` (axial scale factor and its
self-calibration), :mod:`.sphere` (robust circle fits), :mod:`.surface` (levels,
sub-pixel surface, far field), :mod:`.reference` (the undeformed surface level from
pre-contact frames), :mod:`.folds` (fold detection and size),
:mod:`.frames` (per-frame pipeline), :mod:`.pipeline` (stacks, :func:`analyse_stack`),
:mod:`.track` (stack-level sphere track through the per-frame fits),
:mod:`.sync` (join with a lateral force record). :mod:`.overlay` draws check images
(imports OpenCV drawing and Pillow only when called).
"""

from __future__ import annotations

from afmconfocal.confocal.axial import (
    DEFAULT_AXIAL_SCALE,
    axial_scale_factor,
    calibrate_axial_scale,
)
from afmconfocal.confocal.frames import FLAGS, FrameResult, analyse_frame
from afmconfocal.confocal.pipeline import FRAME_COLUMNS, analyse_record, analyse_stack
from afmconfocal.confocal.reference import ReferenceLevel, reference_level
from afmconfocal.confocal.sync import label_states, sync_frames

__all__ = [
    "analyse_stack",
    "analyse_record",
    "analyse_frame",
    "FrameResult",
    "FLAGS",
    "FRAME_COLUMNS",
    "axial_scale_factor",
    "calibrate_axial_scale",
    "DEFAULT_AXIAL_SCALE",
    "sync_frames",
    "label_states",
    "reference_level",
    "ReferenceLevel",
]
