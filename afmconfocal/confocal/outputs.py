"""Write a stack's analysis to a folder: what ``afmconfocal confocal`` and a pipeline both do.

``OUT/frames.csv`` (columns :data:`~afmconfocal.confocal.pipeline.FRAME_COLUMNS` first, then
diagnostics; SI units), ``OUT/summary.json`` (axial scale used and self-calibrated, leading
side, counts, and ``fold_size_m``: the first fold's largest size before it is pulled under the
probe) and overlay images ``OUT/overlay_NNNN.png`` plus ``OUT/overlay.gif``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from afmconfocal.confocal.pipeline import (
    FRAME_COLUMNS,
    StackAnalysis,
    fold_size_before_pull_under,
)
from afmconfocal.util.atomic import write_text

__all__ = ["stack_summary", "write_stack_outputs"]


def _json_num(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def stack_summary(res: StackAnalysis, *, source: str, mode: str, track: str | None,
                  radius: float | None, skin_thickness_m: float | None = None
                  ) -> dict[str, Any]:
    """The ``summary.json`` object of an analysed stack (SI units; ``skin_thickness_m``:
    the surface skin the fold sizes were measured with, None: none)."""
    stack, table, cal = res.stack, res.table, res.calibration
    return {
        "file": source, "n_frames": stack.n_frames, "mode": mode,
        "track": track or ("smooth" if mode == "precise" else "none"),
        "pixel_size_x_m": stack.pixel_size_x_m, "pixel_size_z_m": stack.pixel_size_z_m,
        "axial_scale": res.axial_scale, "radius_m": radius,
        "skin_thickness_m": skin_thickness_m,
        "axial_scale_estimate": _json_num(cal.estimated) if cal else None,
        "axial_scale_spread": _json_num(cal.spread) if cal else None,
        "axial_scale_mismatch": bool(cal.mismatch) if cal else None,
        "leading_side": "+x" if res.lead_sign > 0 else "-x",
        "frames_with_fold": int(table["fold_detected"].sum()) if len(table) else 0,
        "fold_size_m": _json_num(fold_size_before_pull_under(table)),
        "frames_flagged": int((table["flags"] != "").sum()) if len(table) else 0,
    }


def write_stack_outputs(res: StackAnalysis, out: str | Path, *, source: str, mode: str = "fast",
                        track: str | None = None, radius: float | None = None,
                        overlays: bool = True,
                        skin_thickness_m: float | None = None) -> dict[str, Any]:
    """Write ``frames.csv``, ``summary.json`` and (``overlays``) the overlay images to ``out``.

    Parameters
    ----------
    res : StackAnalysis
        From :func:`~afmconfocal.confocal.pipeline.analyse_record`.
    out : str or Path
        The folder (created).
    source : str
        The stack file, for the summary.
    mode, track, radius, skin_thickness_m :
        The options the stack was analysed with, for the summary.
    overlays : bool
        Also draw the fitted sphere, surface and fold on every frame.

    Returns
    -------
    dict
        The summary written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = res.table
    cols = list(FRAME_COLUMNS) + [c for c in table.columns if c not in FRAME_COLUMNS]
    write_text(out / "frames.csv", table[cols].to_csv(index=False, float_format="%.6g"))
    summary = stack_summary(res, source=source, mode=mode, track=track, radius=radius,
                            skin_thickness_m=skin_thickness_m)
    write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    if overlays:
        from afmconfocal.confocal.overlay import write_overlays

        stack = res.stack
        times = stack.frame_times_s
        write_overlays(out, stack.frames, res.frames, dx_m=stack.pixel_size_x_m,
                       dz_act_m=stack.pixel_size_z_m * res.axial_scale,
                       frame_interval_s=float(times[1] - times[0])
                       if stack.n_frames > 1 and math.isfinite(times[1]) else None)
    return summary
