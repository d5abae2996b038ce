"""Prescribed probe path: approach, hold, slide (piecewise linear in time)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Phase", "ProbePath", "indent_hold_slide"]


@dataclass(frozen=True)
class Phase:
    """One straight segment of the probe-centre path.

    Attributes
    ----------
    name : str
        ``approach``, ``hold``, ``slide`` or ``retract``.
    t0, t1 : float
        Start and end times in s.
    start, end : (float, float)
        Probe-centre positions (x, z) in m at ``t0`` and ``t1``.
    """

    name: str
    t0: float
    t1: float
    start: tuple[float, float]
    end: tuple[float, float]


@dataclass(frozen=True)
class ProbePath:
    """Piecewise-linear path of the probe centre."""

    phases: tuple[Phase, ...]

    @property
    def t_end(self) -> float:
        return self.phases[-1].t1

    def phase_at(self, t: float) -> Phase:
        """The phase containing time ``t`` (the earlier one at a boundary)."""
        for ph in self.phases:
            if t <= ph.t1 + 1e-12 * max(1.0, ph.t1):
                return ph
        return self.phases[-1]

    def position(self, t: float) -> np.ndarray:
        """Probe-centre position (x, z) in m at time ``t`` in s."""
        ph = self.phase_at(t)
        s = 0.0 if ph.t1 == ph.t0 else np.clip((t - ph.t0) / (ph.t1 - ph.t0), 0.0, 1.0)
        return (1 - s) * np.asarray(ph.start) + s * np.asarray(ph.end)

    def breakpoints(self) -> np.ndarray:
        """Phase end times in s."""
        return np.array([ph.t1 for ph in self.phases])


def indent_hold_slide(
    radius: float,
    depth: float,
    approach_speed: float,
    hold: float,
    slide_speed: float,
    slide_distance: float,
    initial_gap: float = 0.0,
    retract_distance: float = 0.0,
    retract_speed: float | None = None,
) -> ProbePath:
    """Approach to ``depth`` below the undeformed surface (y = 0), hold, slide along +x,
    then optionally retract (pull off) vertically by ``retract_distance``.

    All lengths in m, speeds in m/s (``retract_speed`` defaults to ``approach_speed``),
    ``hold`` in s. Zero-length phases are dropped.
    """
    z0 = radius + initial_gap
    z1 = radius - depth
    phases = []
    t = 0.0
    t_app = (z0 - z1) / approach_speed
    phases.append(Phase("approach", t, t + t_app, (0.0, z0), (0.0, z1)))
    t += t_app
    if hold > 0:
        phases.append(Phase("hold", t, t + hold, (0.0, z1), (0.0, z1)))
        t += hold
    if slide_distance > 0:
        t_sl = slide_distance / slide_speed
        phases.append(Phase("slide", t, t + t_sl, (0.0, z1), (slide_distance, z1)))
        t += t_sl
    if retract_distance > 0:
        v = approach_speed if retract_speed is None else retract_speed
        x = max(slide_distance, 0.0)
        phases.append(Phase("retract", t, t + retract_distance / v, (x, z1),
                            (x, z1 + retract_distance)))
    return ProbePath(tuple(phases))
