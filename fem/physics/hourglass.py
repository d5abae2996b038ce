"""Hourglass control of the 1-point (reduced-integration) bilinear quadrilateral.

The 1-point rule sees only the deformation gradient at the element centre, so each
element has two zero-energy *hourglass* modes (nodal pattern ``h = (1, -1, 1, -1)``, one
per direction). Following Flanagan and Belytschko (IJNME 17 (1981) 679) the hourglass
vector of an element is

.. math:: q = \\sum_a \\gamma_a x_a, \\qquad
   \\gamma_a = \\tfrac14\\big(h_a - (h\\cdot X_I)\\, \\partial N_a/\\partial X_I(0)\\big),

which vanishes for every affine motion (``gamma . 1 = 0``, ``gamma . X = 0``), so the
patch test holds exactly, and equals the amplitude ``s`` of a nodal pattern ``s h``.

Stabilisation energy (stiffness-based, corotational, total Lagrangian)::

    Pi_hg = 1/2 q~^T H q~,   q~ = R(theta)^T q,   theta = atan2(F21 - F12, F11 + F22),

with ``theta`` the rotation of the polar decomposition of the centre F (closed form in
2D), so the energy is objective: a superposed rigid rotation leaves it unchanged.
``H`` is the reference-frame hourglass stiffness; along the element's local axes
(half-lengths ``a``, ``b`` from the centre Jacobian) it is the bending-exact value of an
incompressible plane-strain continuum (Belytschko and Bindeman, CMAME 88 (1991) 311,
their ASQBI stiffness at nu = 1/2): the mode along axis 1 is pure bending with
curvature ``q / (a b)`` of a beam of depth ``2b``, energy ``(8/3) mu q^2 b / a``, so

    H = scale * (16/3) mu (b/a e1 e1^T + a/b e2 e2^T).

This is the analogue of Abaqus's stiffness-based "enhanced" hourglass control of CPE4RH
(which also reproduces pure bending of a rectangular element exactly); ``scale``
(``[mesh] hourglass_scale``) multiplies it. Energy, forces and the exact tangent
(including the rotation's first and second derivatives) are vectorised over elements.
"""

from __future__ import annotations

import numpy as np

from fem.core.element import CENTRE, element_dofs, shape_gradients

__all__ = ["HourglassControl", "hourglass_vectors"]

_H = np.array([1.0, -1.0, 1.0, -1.0])
_ALPHA = np.array([0.0, -1.0, 1.0, 0.0])  # d(F21 - F12)/dF
_BETA = np.array([1.0, 0.0, 0.0, 1.0])  # d(F11 + F22)/dF
_W = np.array([[0.0, -1.0], [1.0, 0.0]])  # dR/dtheta = R W


def hourglass_vectors(points: np.ndarray, cells: np.ndarray):
    """Flanagan-Belytschko vectors ``gamma`` (n_cells, 4), centre Jacobians (n_cells, 2, 2).

    Parameters
    ----------
    points : (n_nodes, 2) ndarray
        Reference coordinates in m.
    cells : (n_cells, 4) ndarray
        Counter-clockwise node indices.
    """
    Xe = points[cells]
    dNdxi = shape_gradients(CENTRE)[0]  # (a, k)
    Jac = np.einsum("eaI,ak->eIk", Xe, dNdxi)
    det = Jac[:, 0, 0] * Jac[:, 1, 1] - Jac[:, 0, 1] * Jac[:, 1, 0]
    inv = np.stack([np.stack([Jac[:, 1, 1], -Jac[:, 0, 1]], -1),
                    np.stack([-Jac[:, 1, 0], Jac[:, 0, 0]], -1)], -2) / det[:, None, None]
    b = np.einsum("ak,ekJ->eaJ", dNdxi, inv)  # dN_a/dX_J at the centre
    hX = np.einsum("a,eaI->eI", _H, Xe)
    gamma = 0.25 * (_H[None, :] - np.einsum("eI,eaI->ea", hX, b))
    return gamma, Jac


class HourglassControl:
    """Corotational stiffness-based hourglass stabilisation of 1-point Q1 cells.

    Parameters
    ----------
    points : (n_nodes, 2) ndarray
        Reference coordinates in m.
    cells : (n_cells, 4) ndarray
        Counter-clockwise node indices.
    shear_modulus : float or (n_cells,) ndarray
        mu in Pa that scales the stiffness (per cell for a graded layer).
    scale : float
        Multiplier of the bending-exact stiffness (1: the module's ``H``).
    """

    def __init__(self, points: np.ndarray, cells: np.ndarray, shear_modulus, scale: float = 1.0):
        if not scale > 0:
            raise ValueError(f"[mesh] hourglass_scale must be > 0, not {scale!r}")
        self.gamma, Jac = hourglass_vectors(points, cells)
        self.dofs = element_dofs(cells)
        ne = len(cells)
        a = np.hypot(Jac[:, 0, 0], Jac[:, 1, 0])  # half-lengths along the local axes
        b = np.abs(Jac[:, 0, 0] * Jac[:, 1, 1] - Jac[:, 0, 1] * Jac[:, 1, 0]) / a
        e1 = Jac[:, :, 0] / a[:, None]
        e2 = np.stack([-e1[:, 1], e1[:, 0]], axis=1)
        k = scale * (16.0 / 3.0) * np.broadcast_to(np.asarray(shear_modulus, float), (ne,))
        self.H = (((k * b / a)[:, None, None] * e1[:, :, None] * e1[:, None, :])
                  + ((k * a / b)[:, None, None] * e2[:, :, None] * e2[:, None, :]))
        # dq/du_e (2 x 8): q_i = sum_a gamma_a u_(a, i)
        Q = np.zeros((ne, 2, 8))
        Q[:, 0, 0::2] = self.gamma
        Q[:, 1, 1::2] = self.gamma
        self.Q = Q

    def hourglass_vector(self, u: np.ndarray) -> np.ndarray:
        """q (n_cells, 2) in m from nodal displacements ``u`` (m)."""
        return np.matmul(self.Q, u[self.dofs][:, :, None])[..., 0]

    def evaluate(self, u: np.ndarray, Fc: np.ndarray, Gc: np.ndarray, matrix: bool = True):
        """Hourglass energy (J/m, per cell), element forces (n_cells, 8) and tangents.

        Parameters
        ----------
        u : (n_dofs,) ndarray
            Nodal displacements in m.
        Fc : (n_cells, 4) ndarray
            Flattened centre deformation gradients.
        Gc : (n_cells, 4, 8) ndarray
            Centre deformation-gradient operator (``F - I = Gc @ u_e``).
        matrix : bool
            Also return the element tangents (n_cells, 8, 8).
        """
        q = self.hourglass_vector(u)
        a_ = Fc[:, 2] - Fc[:, 1]
        b_ = Fc[:, 0] + Fc[:, 3]
        r2 = a_ * a_ + b_ * b_
        c, s = b_ / np.sqrt(r2), a_ / np.sqrt(r2)  # cos, sin of theta
        qt = np.stack([c * q[:, 0] + s * q[:, 1], -s * q[:, 0] + c * q[:, 1]], axis=1)  # R^T q
        g = np.matmul(self.H, qt[:, :, None])[..., 0]
        energy = 0.5 * (g * qt).sum(1)
        # d theta / dF and d theta / du_e
        th_a, th_b = b_ / r2, -a_ / r2
        thF = th_a[:, None] * _ALPHA + th_b[:, None] * _BETA
        t = np.matmul(thF[:, None, :], Gc)[:, 0, :]  # (e, 8)
        RT = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)  # R^T
        A = np.matmul(RT, self.Q)  # d q~ / du at fixed theta (e, 2, 8)
        v = qt @ _W.T  # W q~
        gv = (g * v).sum(1)
        fe = np.matmul(np.swapaxes(A, 1, 2), g[:, :, None])[..., 0] - gv[:, None] * t
        if not matrix:
            return energy, fe, None
        B = A - v[:, :, None] * t[:, None, :]  # d q~ / du (e, 2, 8)
        Ke = np.matmul(np.swapaxes(B, 1, 2), np.matmul(self.H, B))
        wg = np.matmul(np.swapaxes(A, 1, 2), (g @ _W)[:, :, None])[..., 0]  # A^T W^T g
        Ke -= wg[:, :, None] * t[:, None, :] + t[:, :, None] * wg[:, None, :]
        Ke -= ((g * qt).sum(1))[:, None, None] * t[:, :, None] * t[:, None, :]
        # second derivatives of theta(a, b)
        r4 = r2 * r2
        th_aa, th_bb, th_ab = -2 * a_ * b_ / r4, 2 * a_ * b_ / r4, (a_ * a_ - b_ * b_) / r4
        thFF = (th_aa[:, None, None] * np.outer(_ALPHA, _ALPHA)
                + th_bb[:, None, None] * np.outer(_BETA, _BETA)
                + th_ab[:, None, None] * (np.outer(_ALPHA, _BETA) + np.outer(_BETA, _ALPHA)))
        Ke -= gv[:, None, None] * np.matmul(np.swapaxes(Gc, 1, 2), np.matmul(thFF, Gc))
        return energy, fe, Ke
