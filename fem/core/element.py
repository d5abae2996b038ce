"""Bilinear quadrilateral (Q1), total Lagrangian geometry, 2 x 2 Gauss or 1-point quadrature.

``quad_geometry(..., rule="2x2")`` (full integration, the Q1/P0 substrate) or
``rule="centre"`` (one point at the element centre with weight 4: reduced integration,
the Q1/P0-R element of :mod:`fem.physics.hourglass`). In 2D the deformed area of a bilinear quad
is exactly ``4 det(dx/dxi)`` at the centre, so the centre ``J`` equals the mean
dilatation ``v/V`` of the full rule.

Flattened 2 x 2 tensors use the index ``2 i + J`` (``F11, F12, F21, F22``).
Element DOFs are node-major: ``[u1x, u1y, u2x, u2y, ...]``.

:func:`element_response` is the one element kernel of the continuum items (substrate,
layer, Prony overstress): ``F`` at every quadrature point of every element, a pointwise
law's energy density, first Piola stress and tangent, and from those the energy, the
element force vectors ``int G^T P dV`` and stiffness matrices ``int G^T A G dV``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["CENTRE", "GAUSS_2X2", "ElementResponse", "PointLaw", "QuadGeometry",
           "element_dofs", "element_response", "quad_geometry", "shape_gradients"]

#: A pointwise material law: ``law(F, tangent) -> (psi, P, A)`` with the flattened
#: deformation gradients ``F`` (n_cells, n_gauss, 4), the energy density ``psi`` (J/m^3,
#: (n_cells, n_gauss)), the first Piola stress ``P`` (Pa, (..., 4)) and its tangent
#: ``A = dP/dF`` (Pa, (..., 4, 4); None unless ``tangent``).
PointLaw = Callable[[np.ndarray, bool], tuple[np.ndarray, np.ndarray, np.ndarray | None]]

_g = 1.0 / np.sqrt(3.0)
#: Gauss points (4, 2) in the reference square [-1, 1]^2 and unit weights.
GAUSS_2X2 = np.array([[-_g, -_g], [_g, -_g], [_g, _g], [-_g, _g]])
#: The 1-point rule: the element centre (weight 4).
CENTRE = np.zeros((1, 2))
_XI = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def shape_gradients(xi: np.ndarray) -> np.ndarray:
    """Derivatives dN_a/dxi_k of the Q1 shape functions, shape (n_points, 4, 2)."""
    xi = np.atleast_2d(xi)
    d = np.empty((len(xi), 4, 2))
    d[:, :, 0] = 0.25 * _XI[:, 0] * (1 + xi[:, None, 1] * _XI[:, 1])
    d[:, :, 1] = 0.25 * _XI[:, 1] * (1 + xi[:, None, 0] * _XI[:, 0])
    return d


def element_dofs(cells: np.ndarray) -> np.ndarray:
    """Global DOF indices per element, shape (n_cells, 8), node-major."""
    return np.stack([2 * cells, 2 * cells + 1], axis=-1).reshape(len(cells), -1)


@dataclass(frozen=True)
class QuadGeometry:
    """Precomputed reference-configuration quantities of all elements.

    Attributes
    ----------
    dNdX : (n_cells, n_gauss, 4, 2) ndarray
        Shape-function gradients at the Gauss points (cell, gauss, node, dim), 1/m;
        ``n_gauss`` is 4 (``rule="2x2"``) or 1 (``rule="centre"``).
    dV : (n_cells, n_gauss) ndarray
        Gauss weight times Jacobian determinant (reference area per point, m^2 per m).
    G : (n_cells, n_gauss, 4, 8) ndarray
        Deformation-gradient operator: ``F - I = G @ u_e`` (flattened F).
    volume : (n_cells,) ndarray
        Reference element areas (m^2 per unit thickness).
    dofs : (n_cells, 8) ndarray
        Element DOF indices.
    """

    dNdX: np.ndarray
    dV: np.ndarray
    G: np.ndarray
    volume: np.ndarray
    dofs: np.ndarray

    def deformation_gradient(self, u: np.ndarray) -> np.ndarray:
        """Flattened F at all Gauss points, shape (n_cells, n_gauss, 4), from nodal ``u`` (m)."""
        F = np.matmul(self.G, u[self.dofs][:, None, :, None])[..., 0]
        F[..., 0] += 1.0
        F[..., 3] += 1.0
        return F

    def element_forces(self, P: np.ndarray) -> np.ndarray:
        """Element force vectors ∫ Gᵀ P dV, shape (n_cells, 8), from the flattened first
        Piola-Kirchhoff stress ``P`` (n_cells, n_gauss, 4) at the Gauss points."""
        GT = np.swapaxes(self.G, -1, -2)
        return np.einsum("egia,ega->ei", GT, P * self.dV[..., None])

    def element_stiffness(self, A: np.ndarray) -> np.ndarray:
        """Element matrices ∫ Gᵀ A G dV, shape (n_cells, 8, 8), from the flattened
        tangent ``A = dP/dF`` (n_cells, n_gauss, 4, 4) at the Gauss points."""
        ne = len(self.dV)
        AG = np.matmul(A * self.dV[..., None, None], self.G).reshape(ne, -1, 8)
        return np.matmul(self.G.reshape(ne, -1, 8).transpose(0, 2, 1), AG)  # sum over g

    def assemble(self, fe: np.ndarray, n_dofs: int) -> np.ndarray:
        """Global vector from element vectors ``fe`` (n_cells, 8)."""
        return np.bincount(self.dofs.ravel(), fe.ravel(), minlength=n_dofs)


@dataclass(frozen=True)
class ElementResponse:
    """What :func:`element_response` returns.

    Attributes
    ----------
    F : (n_cells, n_gauss, 4) ndarray
        Flattened deformation gradients at the Gauss points.
    energy : float
        ∫ psi dV over all elements, J/m.
    forces : (n_cells, 8) ndarray
        Element force vectors ∫ Gᵀ P dV, N/m.
    stiffness : (n_cells, 8, 8) ndarray or None
        Element matrices ∫ Gᵀ A G dV, N/m^2 (None unless asked for).
    """

    F: np.ndarray
    energy: float
    forces: np.ndarray
    stiffness: np.ndarray | None


def element_response(geo: QuadGeometry, u: np.ndarray, law: PointLaw,
                     matrix: bool = True) -> ElementResponse:
    """The element kernel: energy, element forces and (``matrix``) element stiffnesses of
    a pointwise law over all elements and Gauss points of ``geo`` at nodal ``u`` (m).

    ``law`` (:data:`PointLaw`) is the item's constitutive piece; it may raise
    ``FloatingPointError`` (an inadmissible ``F``). An item with element-level terms
    (the mean dilatation's pressure) adds them to the returned arrays.
    """
    F = geo.deformation_gradient(u)
    psi, P, A = law(F, matrix)
    energy = float((psi * geo.dV).sum())
    forces = geo.element_forces(P)
    return ElementResponse(F, energy, forces, geo.element_stiffness(A) if matrix else None)


def quad_geometry(points: np.ndarray, cells: np.ndarray, rule: str = "2x2") -> QuadGeometry:
    """Precompute Gauss-point gradients, weights and the F operator for Q1 cells.

    Parameters
    ----------
    points : (n_nodes, 2) ndarray
        Reference coordinates in m.
    cells : (n_cells, 4) ndarray
        Counter-clockwise node indices.
    rule : {"2x2", "centre"}
        Full 2 x 2 Gauss quadrature (unit weights) or the 1-point rule (weight 4).

    Returns
    -------
    QuadGeometry
    """
    if rule == "2x2":
        xi, weight = GAUSS_2X2, 1.0
    elif rule == "centre":
        xi, weight = CENTRE, 4.0
    else:
        raise ValueError(f"quadrature rule must be '2x2' or 'centre', not {rule!r}")
    dNdxi = shape_gradients(xi)  # (g, a, k)
    Xe = points[cells]  # (e, a, I)
    Jac = np.einsum("eaI,gak->egIk", Xe, dNdxi)
    det = Jac[..., 0, 0] * Jac[..., 1, 1] - Jac[..., 0, 1] * Jac[..., 1, 0]
    if np.any(det <= 0):
        raise ValueError("mesh has inverted or degenerate cells")
    inv = np.empty_like(Jac)
    inv[..., 0, 0] = Jac[..., 1, 1] / det
    inv[..., 1, 1] = Jac[..., 0, 0] / det
    inv[..., 0, 1] = -Jac[..., 0, 1] / det
    inv[..., 1, 0] = -Jac[..., 1, 0] / det
    dNdX = np.einsum("gak,egkJ->egaJ", dNdxi, inv)
    dV = det if weight == 1.0 else weight * det
    ne, ng = len(cells), len(xi)
    G = np.zeros((ne, ng, 4, 8))
    for i in range(2):
        for J in range(2):
            G[:, :, 2 * i + J, i::2] = dNdX[:, :, :, J]
    return QuadGeometry(dNdX=dNdX, dV=dV, G=G, volume=dV.sum(axis=1), dofs=element_dofs(cells))
