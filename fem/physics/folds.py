"""Fold detection, fold size and fold events along the slide.

A fold is the stretch of surface enclosed by self-contact: every active pair (slave
node ``s`` on master segment ``(m, m + 1)``) folds the surface between them, nodes
``min(s, m) .. max(s, m + 1)``, and overlapping stretches merge into one fold. Its size
is half the current contour length of the stretch, as in the paper ("half of the
contour length from one end of the fold to the other"). Using the enclosed stretch
rather than the contacting nodes alone keeps the size steady when a pair inside a
closed fold drops out for an increment. A fold *counts* only when its size reaches
``max(min_size, min_elements * h)`` (defaults 0.5 um and two elements): the crease
nucleates at the singular contact line and its first slit is one element wide, and a
0.35 um slit can appear at the force peak of a non-folding case (``fem.md`` section 9).

Events (probe travel ``x`` in m): ``contact`` (first self-contact of any size),
``nucleation`` (a fold is counted; the first one is the summary's nucleation point),
``under_probe`` (a counted fold's centre passes
behind the probe centre), ``release`` (a counted fold disappears: its self-contact
shrinks below half the threshold, a hysteresis so that a fold hovering at the threshold
is not released and nucleated again) and ``reopened`` (it disappears ahead of the probe
while the lateral force holds up). A disappearance is a release when the fold had
passed under the probe centre (``trailing``, the paper's trailing-edge release) or when
the lateral force has dropped ``slip_drop`` below its running maximum (``slip``: the
interface slips at the static-friction peak and the fold opens, the paper's "F_L drops
precipitously ... returning the surface to an unfolded state"). One fold is tracked at a
time, from its nucleation to its release; a fold that forms ahead meanwhile is
nucleated once the tracked one has been released.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["FoldTracker", "fold_runs", "fold_spans"]


def fold_runs(idx: np.ndarray, x: np.ndarray, gap: int = 2) -> list[tuple[int, int, float]]:
    """Contiguous runs of sorted surface indices: ``(first, last, half contour length)``.

    Parameters
    ----------
    idx : ndarray of int
        Surface indices in self-contact.
    x : (n, 2) ndarray
        Current surface node positions in m.
    gap : int
        Largest index step bridged inside one run.
    """
    if len(idx) == 0:
        return []
    idx = np.sort(idx)
    breaks = np.flatnonzero(np.diff(idx) > gap)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(idx) - 1]])
    seg = np.hypot(*np.diff(x, axis=0).T)
    csum = np.concatenate([[0.0], np.cumsum(seg)])
    return [(int(idx[a]), int(idx[b]), 0.5 * float(csum[idx[b]] - csum[idx[a]]))
            for a, b in zip(starts, ends, strict=True)]


def fold_spans(slaves: np.ndarray, masters: np.ndarray, x: np.ndarray
               ) -> list[tuple[int, int, float]]:
    """Folds enclosed by self-contact pairs: ``(first, last, half contour length)``.

    Parameters
    ----------
    slaves, masters : ndarray of int
        Surface indices of each active pair's slave node and master segment start.
    x : (n, 2) ndarray
        Current surface node positions in m.
    """
    if len(slaves) == 0:
        return []
    lo = np.minimum(slaves, masters)
    hi = np.maximum(slaves, masters + 1)
    order = np.argsort(lo)
    lo, hi = lo[order], hi[order]
    reach = np.maximum.accumulate(hi)
    start = np.concatenate([[True], lo[1:] > reach[:-1]])
    first = lo[start]
    last = np.maximum.reduceat(hi, np.flatnonzero(start))
    seg = np.hypot(*np.diff(x, axis=0).T)
    csum = np.concatenate([[0.0], np.cumsum(seg)])
    return [(int(a), int(b), 0.5 * float(csum[b] - csum[a]))
            for a, b in zip(first, last, strict=True)]


@dataclass
class FoldTracker:
    """Follows folds over converged increments (call it like a solver hook).

    Parameters
    ----------
    selfcontact : fem.physics.selfcontact.SelfContact
        The self-contact item.
    position : callable
        ``position(t)`` -> probe centre (x, y) in m.
    h : float
        Surface element size in m.
    min_size, min_elements : float
        A fold counts once its size reaches ``max(min_size, min_elements h)`` (m).
    release_travel : float, optional
        A counted fold has opened when it stays below half the threshold over this
        probe travel in m (default: the threshold); the event is dated where it
        opened: ``"release"`` once the fold had passed under the probe centre (the
        trailing-edge release), else ``"reopened"`` (it opened again ahead). A
        one-node contact at the mouth of a crease flickers open and shut between
        increments (measured: a 0.89 um fold at h = 0.4 um read 0 for one increment
        with the lateral force still rising smoothly); that is no release.
    slip_drop : float
        Fraction below its running maximum the lateral force must have fallen for a
        fold that opens ahead of the probe centre to count as released by slip.
    match_distance : float
        A counted fold within this distance (m) of the tracked fold's last centre is the
        tracked fold, unless the tracked fold had passed behind the probe centre and
        this one is ahead of it. Any other fold is a new one: it is nucleated (a
        ``nucleation`` event per fold) once the tracked fold has been released.
    """

    selfcontact: object
    position: object
    h: float
    min_size: float = 0.5e-6
    min_elements: float = 2.0
    release_travel: float | None = None
    slip_drop: float = 0.25
    match_distance: float = 3e-6
    sizes: list = field(default_factory=list)
    events: list = field(default_factory=list)
    max_size: float = 0.0
    _counted: bool = False
    _behind: bool = False
    _contact: bool = False
    _pending: dict | None = None
    _force_max: float = 0.0

    @property
    def threshold(self) -> float:
        return max(self.min_size, self.min_elements * self.h)

    def measure(self, u: np.ndarray) -> list[tuple[float, float]]:
        """(size, centre x) of every fold run in state ``u`` (any size)."""
        sc = self.selfcontact
        slaves, masters, *_ = sc.active_pairs(u)
        x = sc.positions(u)
        return [(size, float(x[a:b + 1, 0].mean()))
                for a, b, size in fold_spans(slaves, masters, x)]

    def __call__(self, t: float, u: np.ndarray, iterations: int = 0,
                 lateral_force: float | None = None) -> None:
        """Record the converged state ``u`` at time ``t`` (``lateral_force`` in any unit:
        only its ratio to the running maximum is used)."""
        c = self.position(t)
        slip = False
        if lateral_force is not None:
            self._force_max = max(self._force_max, float(lateral_force))
            slip = lateral_force < (1.0 - self.slip_drop) * self._force_max
        folds = self.measure(u)
        size = max((f[0] for f in folds), default=0.0)
        self.sizes.append(size)
        travel = float(c[0])
        if folds and not self._contact:
            self._contact = True
            self.events.append({"event": "contact", "x_m": travel, "t_s": t,
                                "fold_x_m": folds[0][1], "size_m": size})
        # a counted fold stays counted down to half the threshold (hysteresis)
        keep = 0.5 * self.threshold if self._counted else self.threshold
        counted = [f for f in folds if f[0] >= keep]
        if counted:
            self.max_size = max(self.max_size, max(f[0] for f in counted))
        if self._counted:
            # the tracked fold is the counted one nearest its last centre; a fold born
            # ahead of the probe is another fold once the tracked one was behind it
            near = [f for f in counted if abs(f[1] - self._last[1]) <= self.match_distance
                    and not (self._behind and f[1] > c[0])]
            if near:
                self._pending = None  # it closed again: no release
                self._follow(min(near, key=lambda f: abs(f[1] - self._last[1])), travel, t, c)
                return
            if self._pending is None:
                # released at the trailing edge once under the probe, or by the slip of
                # the interface; a fold that opens again ahead of the probe centre while
                # the force holds up has "reopened"
                self._pending = {"event": "release" if self._behind or slip else "reopened",
                                 "x_m": travel, "t_s": t, "fold_x_m": self._last[1],
                                 "trailing": bool(self._behind), "slip": bool(slip)}
            travel_open = self.threshold if self.release_travel is None else self.release_travel
            if travel - self._pending["x_m"] >= travel_open:
                self.events.append(self._pending)
                self._pending = None
                self._counted = False
            return
        new = [f for f in counted if f[0] >= self.threshold]
        if new:
            big = max(new)
            self.events.append({"event": "nucleation", "x_m": travel, "t_s": t,
                                "fold_x_m": big[1], "size_m": big[0]})
            self._counted, self._behind = True, False
            self._follow(big, travel, t, c)

    def _follow(self, fold: tuple[float, float], travel: float, t: float, c) -> None:
        """Update the tracked fold; date its passage behind the probe centre."""
        if not self._behind and fold[1] < c[0]:
            self._behind = True
            self.events.append({"event": "under_probe", "x_m": travel, "t_s": t,
                                "fold_x_m": fold[1], "size_m": fold[0]})
        self._last = fold

    def first(self, name: str) -> dict | None:
        """The first event called ``name`` (or None)."""
        return next((e for e in self.events if e["event"] == name), None)

    def summary(self) -> dict:
        """``fold_detected``, ``fold_size_max_m``, nucleation/release travel, events."""
        nuc, rel = self.first("nucleation"), self.first("release")
        events = self.events
        if self._pending is not None:  # open at the end, not yet over release_travel
            events = events + [dict(self._pending, confirmed=False)]
            if self._pending["event"] == "release":
                rel = rel or events[-1]
        return {
            "fold_detected": nuc is not None,
            "fold_size_max_m": float(self.max_size),
            "fold_size_raw_max_m": float(max(self.sizes, default=0.0)),
            "fold_threshold_m": float(self.threshold),
            "fold_nucleation_x_m": None if nuc is None else nuc["x_m"],
            "fold_release_x_m": None if rel is None else rel["x_m"],
            "fold_events": events,
        }
