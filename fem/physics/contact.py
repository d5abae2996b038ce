"""Probe item: frictionless penalty contact of a rigid circle with the top-surface nodes.

Each top node ``i`` has the gap ``g_i = |x_i - c| - R`` to the rigid circle of centre
``c`` (prescribed by a :class:`~fem.core.path.ProbePath`) and radius ``R``. The penalty
potential ``Pi = sum_i k_i/2 <-g_i>^2`` uses ``k_i = eps_n A_i`` with the reference
tributary length ``A_i`` (so ``eps_n`` is a stiffness per area, N/m^3).
"""

from __future__ import annotations

import numpy as np

from fem.core.items import Evaluation, Item
from fem.core.mesh import Mesh
from fem.core.path import ProbePath

__all__ = ["RigidCircleContact"]


class RigidCircleContact(Item):
    """Rigid circular probe on a prescribed path, frictionless normal penalty contact.

    Parameters
    ----------
    mesh : Mesh
        Substrate mesh; its top nodes are the contact candidates.
    radius : float
        Probe radius R in m.
    path : ProbePath
        Probe-centre path.
    penalty : float
        ``eps_n`` in N/m^3 (typically 10-100 mu / h_min).
    curvature : {"converged", "trial", None}
        Gaps used in the curvature term ``k g (I - n n)/d`` of the tangent: of the last
        converged state (bounded, default, as FElupe), of the trial state (consistent),
        or none.
    """

    def __init__(self, mesh: Mesh, radius: float, path: ProbePath, penalty: float,
                 curvature: str | None = "converged"):
        self.nodes = mesh.top
        self.X = mesh.points[self.nodes]
        self.k = penalty * mesh.top_tributary()
        self.length = mesh.top_tributary()
        self.radius = float(radius)
        self.path = path
        self.curvature = curvature
        self.dofs = np.stack([2 * self.nodes, 2 * self.nodes + 1], axis=1)
        self.n_dofs = mesh.n_dofs
        self.centre = path.position(0.0)
        self._gap_converged = np.zeros(len(self.nodes))

    # -- item interface -------------------------------------------------------------
    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """2 x 2 diagonal blocks of the top nodes."""
        rows = np.repeat(self.dofs[:, :, None], 2, axis=2)
        cols = np.repeat(self.dofs[:, None, :], 2, axis=1)
        return rows.ravel(), cols.ravel()

    def update(self, time: float) -> None:
        """Move the probe centre to its position at ``time`` (s)."""
        self.centre = self.path.position(time)

    def commit(self, u: np.ndarray) -> None:
        """Store the converged gaps (for the curvature term)."""
        self._gap_converged = self.gaps(u)[0]

    def gaps(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gaps (m), outward normals and centre distances of all top nodes."""
        x = self.X + u[self.dofs]
        r = x - self.centre
        d = np.maximum(np.hypot(r[:, 0], r[:, 1]), 1e-12 * self.radius)
        return d - self.radius, r / d[:, None], d

    def nodal_forces(self, u: np.ndarray) -> np.ndarray:
        """Force of the probe on each top node, (n_top, 2) in N/m (per unit thickness)."""
        g, n, _ = self.gaps(u)
        return (self.k * np.maximum(-g, 0.0))[:, None] * n

    def evaluate(self, u: np.ndarray, matrix: bool = True) -> Evaluation:
        """Penalty energy, residual and 2 x 2 nodal tangents."""
        g, n, d = self.gaps(u)
        pen = np.maximum(-g, 0.0)
        energy = float(0.5 * (self.k * pen**2).sum())
        fn = -(self.k * pen)[:, None] * n  # dPi/dx
        vector = np.zeros(self.n_dofs)
        vector[self.dofs.ravel()] = fn.ravel()
        reaction = float(np.hypot(*fn.sum(axis=0)))
        if not matrix:
            return Evaluation(energy, vector, reaction=reaction)
        active = (pen > 0).astype(float)
        nn = n[:, :, None] * n[:, None, :]
        Kn = (self.k * active)[:, None, None] * nn
        if self.curvature is not None:
            gc = np.minimum(g if self.curvature == "trial" else self._gap_converged, 0.0)
            Kn += (self.k * active * gc / d)[:, None, None] * (np.eye(2) - nn)
        return Evaluation(energy, vector, Kn.ravel(), reaction)

    # -- results ---------------------------------------------------------------------
    def line_force(self, u: np.ndarray) -> tuple[float, float]:
        """(lateral, normal) line forces of the probe on the substrate in N/m.

        Lateral is positive along +x (the sliding direction); normal is positive
        pressing into the substrate (-y).
        """
        f = self.nodal_forces(u)
        return float(f[:, 0].sum()), float(-f[:, 1].sum())

    def pressure(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Current x (m) and contact pressure (Pa, force / reference tributary length)."""
        f = self.nodal_forces(u)
        x = self.X[:, 0] + u[self.dofs[:, 0]]
        return x, np.hypot(f[:, 0], f[:, 1]) / self.length
