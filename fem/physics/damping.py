"""Damping item: viscous pseudo-dynamics that carries the solver through snaps.

Abaqus ``STABILIZE``-style: a lumped viscous force ``c M_i (u_i - u_i,n) / dt`` on every
node (``M_i`` the nodal share of the reference area, m^2 per m) with the potential
``c M_i |u_i - u_i,n|^2 / (2 dt)`` and the diagonal tangent ``c M_i / dt``. The
coefficient is ``c = factor mu / (v_ref H)`` (Pa s / m^2): at the reference speed
``v_ref`` the damping body force is ``factor`` times the elastic stress gradient
``mu / H`` of the substrate, so it is negligible in quasi-static sliding and large
only in a snap, where velocities are orders of magnitude higher. The dissipated
energy of every converged increment is accumulated; the run reports its fraction of
the external work.

**Adaptive** (as Abaqus' adaptive stabilisation): the solver multiplies ``c`` by
``scale`` in [1, ``max_scale``]; :meth:`adapt` doubles it when an increment fails at a
small step (the slow passage of a fold snap, where Newton converges only for steps of
~1e-5 s while the fold creeps: measured 5.5 kPa, h = 0.25 um, where ten times the
damping passed x = 9.87 -> 10.0 um in 172 s against 243 s, and the fixed damping then
stopped at the minimum increment) and relaxes it by 0.8 per easy increment once the
steps are long again. ``scale_max`` records the largest value used.
"""

from __future__ import annotations

import numpy as np

from fem.core.items import Evaluation, Item

__all__ = ["ViscousDamping"]


class ViscousDamping(Item):
    """Lumped viscous damping (see the module docstring).

    Parameters
    ----------
    mesh : Mesh
        Substrate mesh.
    coefficient : float
        ``c`` in Pa s / m^2.
    max_scale : float
        Largest adaptive multiplier of ``c`` (1: fixed damping).
    fixed : ndarray, optional
        Constrained DOFs (ignored in the tangent's pattern).
    """

    def __init__(self, mesh, coefficient: float, max_scale: float = 1.0):
        area = np.zeros(mesh.n_nodes)
        x, y = mesh.points[mesh.cells, 0], mesh.points[mesh.cells, 1]
        cell_area = 0.5 * np.abs((x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y).sum(1))
        np.add.at(area, mesh.cells.ravel(), np.repeat(cell_area / 4, 4))
        self.m = np.repeat(area, 2)
        self.c = float(coefficient)
        self.n_dofs = mesh.n_dofs
        self.u_n = np.zeros(self.n_dofs)
        self.time = self.t_n = 0.0
        self.dissipated = 0.0
        self.max_scale = max(float(max_scale), 1.0)
        self.scale = self.scale_max = 1.0

    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        d = np.arange(self.n_dofs)
        return d, d

    def update(self, time: float) -> None:
        self.time = float(time)

    def adapt(self, harder: bool) -> None:
        """Double the damping (``harder``) or relax it by 0.8, within [1, max_scale]."""
        self.scale = min(max(self.scale * (2.0 if harder else 0.8), 1.0), self.max_scale)
        self.scale_max = max(self.scale_max, self.scale)

    def _rate(self) -> float:
        dt = self.time - self.t_n
        return self.scale * self.c / dt if dt > 0 else 0.0

    def evaluate(self, u: np.ndarray, matrix: bool = True) -> Evaluation:
        w = self._rate() * self.m
        du = u - self.u_n
        return Evaluation(float(0.5 * (w * du**2).sum()), w * du, w.copy() if matrix else None)

    def commit(self, u: np.ndarray) -> None:
        """Accumulate ``c M |du|^2 / dt`` and store the converged state."""
        self.dissipated += float((self._rate() * self.m * (u - self.u_n) ** 2).sum())
        self.u_n = u.copy()
        self.t_n = self.time
