"""Neo-Hookean material laws in plane strain (pure functions, flattened 2 x 2 tensors).

The isochoric part is ``psi = mu/2 (J^(-2/3) I1 - 3)`` with ``I1 = tr(F^T F) + 1``
(``F33 = 1``); the volumetric part ``U(J) = kappa/2 (J - 1)^2`` acts on the element
mean dilatation (see :mod:`fem.physics.solid`). Index convention: ``2 i + J``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "CofactorDerivative",
    "cofactor",
    "determinant",
    "log_strain_xx",
    "neo_hooke_isochoric",
    "volumetric",
]

#: d cof(F) / dF, constant in 2D (flattened 4 x 4).
CofactorDerivative = np.array(
    [[0, 0, 0, 1], [0, 0, -1, 0], [0, -1, 0, 0], [1, 0, 0, 0]], dtype=float
)

# index maps for the term F^-T_iL F^-T_kJ of the isochoric tangent (a = 2i+J, b = 2k+L)
_row_i, _row_J = np.divmod(np.arange(4), 2)
_IL = 2 * _row_i[:, None] + _row_J[None, :]
_KJ = 2 * _row_i[None, :] + _row_J[:, None]


def determinant(F: np.ndarray) -> np.ndarray:
    """det F of flattened 2 x 2 tensors (..., 4)."""
    return F[..., 0] * F[..., 3] - F[..., 1] * F[..., 2]


def cofactor(F: np.ndarray) -> np.ndarray:
    """cof F = J F^-T of flattened 2 x 2 tensors (..., 4)."""
    return np.stack([F[..., 3], -F[..., 2], -F[..., 1], F[..., 0]], axis=-1)


def neo_hooke_isochoric(
    F: np.ndarray, mu: float, tangent: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Isochoric neo-Hookean energy density, first Piola stress and tangent.

    Parameters
    ----------
    F : (..., 4) ndarray
        Flattened in-plane deformation gradients (``J > 0``).
    mu : float
        Shear modulus in Pa.
    tangent : bool, optional
        Also return ``A = dP/dF``.

    Returns
    -------
    psi : (...) ndarray
        Energy density in J/m^3.
    P : (..., 4) ndarray
        First Piola-Kirchhoff stress in Pa.
    A : (..., 4, 4) ndarray or None
        ``A[iJ, kL] = dP_iJ / dF_kL`` in Pa.

    Notes
    -----
    .. math::
        P = \\mu J^{-2/3} (F - I_1/3\\, F^{-T}),\\quad
        A = \\mu J^{-2/3}\\big[\\mathbb{I} - \\tfrac23 (F\\otimes F^{-T} + F^{-T}\\otimes F)
        + \\tfrac29 I_1 F^{-T}\\otimes F^{-T} + \\tfrac{I_1}{3} F^{-T}_{iL}F^{-T}_{kJ}\\big]
    """
    J = determinant(F)
    FiT = cofactor(F) / J[..., None]
    I1 = np.einsum("...a,...a->...", F, F) + 1.0
    c = mu * J ** (-2.0 / 3.0)
    psi = 0.5 * (c * I1 - 3.0 * mu)
    P = c[..., None] * (F - (I1 / 3.0)[..., None] * FiT)
    if not tangent:
        return psi, P, None
    # component-first loops over the 10 independent entries of the symmetric 4 x 4
    # tangent: contiguous elementwise work on all points at once (no loop over elements)
    f = np.moveaxis(F, -1, 0)
    g = np.moveaxis(FiT, -1, 0)
    A = np.empty((4, 4) + J.shape)
    w1, w2 = (2.0 / 9.0) * I1, I1 / 3.0
    for a in range(4):
        for b in range(a, 4):
            v = w1 * g[a] * g[b] - (2.0 / 3.0) * (f[a] * g[b] + g[a] * f[b])
            v += w2 * g[_IL[a, b]] * g[_KJ[a, b]]
            if a == b:
                v += 1.0
            v *= c
            A[a, b] = v
            if a != b:
                A[b, a] = v
    A = np.moveaxis(A, (0, 1), (-2, -1))
    return psi, P, A


def volumetric(Jbar: np.ndarray, kappa: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Volumetric energy ``U = kappa/2 (J - 1)^2`` and its first two derivatives."""
    return 0.5 * kappa * (Jbar - 1.0) ** 2, kappa * (Jbar - 1.0), np.full_like(Jbar, kappa)


def log_strain_xx(F: np.ndarray) -> np.ndarray:
    """Logarithmic strain component ``LE11 = (1/2 ln(F F^T))_xx`` of flattened F (..., 4)."""
    a = F[..., 0] ** 2 + F[..., 1] ** 2
    b = F[..., 0] * F[..., 2] + F[..., 1] * F[..., 3]
    c = F[..., 2] ** 2 + F[..., 3] ** 2
    m, d = 0.5 * (a + c), 0.5 * (a - c)
    r = np.sqrt(d**2 + b**2)
    l1, l2 = m + r, m - r
    with np.errstate(invalid="ignore", divide="ignore"):
        v1x2 = np.where(r > 1e-14 * m, 0.5 * (1.0 + d / np.where(r > 0, r, 1.0)), 0.5)
    return 0.5 * (np.log(l1) * v1x2 + np.log(l2) * (1.0 - v1x2))
