"""Stiff surface layer item (Supplementary Note 4): extra isochoric neo-Hookean stiffness.

The isochoric neo-Hookean energy is linear in the shear modulus, so a layer of
thickness ``t`` with modulus ``ratio * mu`` on a substrate of modulus ``mu`` is the
substrate item plus this item with ``(ratio - 1) mu`` in the layer. Elements cut by the
layer's lower boundary get the modulus times their volume fraction inside the layer
(the mesh need not resolve ``t``; resolve it with ``surface_element <= t`` for accuracy).
With the 1-point substrate element (``q1p0r``) the layer is integrated at the centre too
and carries its own hourglass stiffness (:mod:`fem.physics.hourglass`) with its extra modulus.
A ratio of 1 or a zero thickness adds nothing (and ``build`` leaves the item out).
"""

from __future__ import annotations

import numpy as np

from fem.core.element import element_response, quad_geometry
from fem.core.items import Evaluation, Item
from fem.physics.hourglass import HourglassControl
from fem.physics.material import neo_hooke_isochoric

__all__ = ["StiffLayer", "layer_fraction"]


def layer_fraction(mesh, thickness: float) -> np.ndarray:
    """Fraction of each cell's height inside ``y > -thickness`` (top surface at y = 0)."""
    y = mesh.points[mesh.cells, 1]
    lo, hi = y.min(1), y.max(1)
    return np.clip((hi - np.maximum(lo, -thickness)) / (hi - lo), 0.0, 1.0) * (hi > -thickness)


class StiffLayer(Item):
    """Extra isochoric stiffness ``(ratio - 1) mu`` in the surface layer.

    Parameters
    ----------
    mesh : Mesh
        Substrate mesh.
    shear_modulus : float
        Substrate mu in Pa.
    thickness : float
        Layer thickness in m.
    modulus_ratio : float
        Layer modulus over substrate modulus.
    element : {"q1p0", "q1p0r"}
        The substrate element (``q1p0r``: 1-point rule plus hourglass control).
    hourglass_scale : float
        Hourglass stiffness multiplier (``q1p0r`` only).
    """

    def __init__(self, mesh, shear_modulus: float, thickness: float, modulus_ratio: float,
                 element: str = "q1p0", hourglass_scale: float = 1.0):
        frac = layer_fraction(mesh, thickness)
        self.cells = np.flatnonzero(frac > 0)
        self.mu = ((modulus_ratio - 1.0) * shear_modulus * frac[self.cells])[:, None]
        rule = "centre" if element == "q1p0r" else "2x2"
        self.geometry = quad_geometry(mesh.points, mesh.cells[self.cells], rule)
        self.hourglass = (HourglassControl(mesh.points, mesh.cells[self.cells], self.mu[:, 0],
                                           hourglass_scale) if rule == "centre" else None)
        self.n_dofs = mesh.n_dofs

    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.geometry.dofs
        return (np.repeat(d[:, :, None], 8, axis=2).ravel(),
                np.repeat(d[:, None, :], 8, axis=1).ravel())

    def evaluate(self, u: np.ndarray, matrix: bool = True) -> Evaluation:
        geo = self.geometry
        res = element_response(geo, u, self._law, matrix)
        fe, energy, Ke = res.forces, res.energy, res.stiffness
        hg = self.hourglass
        if hg is not None:
            e_hg, f_hg, K_hg = hg.evaluate(u, res.F[:, 0], geo.G[:, 0], matrix)
            fe = fe + f_hg
            energy += float(e_hg.sum())
            if matrix:
                Ke = Ke + K_hg
        vector = geo.assemble(fe, self.n_dofs)
        return Evaluation(energy, vector, Ke.ravel() if matrix else None)

    def _law(self, F: np.ndarray, tangent: bool):
        """The extra isochoric neo-Hooke modulus (:data:`fem.core.element.PointLaw`)."""
        return neo_hooke_isochoric(F, self.mu, tangent=tangent)
