"""Compiled element kernel of the Q1/P0 neo-Hookean substrate (optional, numba).

One pass over the elements computes what :class:`fem.physics.solid.NearlyIncompressibleSolid`
otherwise builds from the generic numpy kernel (:func:`fem.core.element.element_response`
with the substrate's pointwise law) in a dozen array passes: ``F`` at each Gauss point,
the isochoric neo-Hooke energy, stress and tangent, the element forces and stiffness,
``b = dv/du`` and the mean dilatation ``J_bar`` with its volumetric terms. The tangent's
geometric pressure term ``p_t G^T (d cof F/dF) G dV`` is linear in the element's constant
``G^T (d cof F/dF) G dV`` (reference geometry only), which is precomputed once per mesh.

The same floating-point operations are done in another order, so the results agree with
the numpy path to rounding (tests: 1e-12 relative), not bit for bit.

The kernel is used when numba is importable (the ``fast`` extra) and the environment
variable ``FEM_KERNEL`` is not ``numpy``; without numba everything runs on the numpy path.
"""

from __future__ import annotations

import functools
import importlib.util
import os

import numpy as np

__all__ = ["KERNEL", "available", "q1p0_response"]

#: Which substrate kernel runs: ``"numba"`` (compiled) or ``"numpy"`` (the fallback).
#: numba itself is imported, and the loop compiled (or loaded from numba's cache), at the
#: first compiled evaluation, so importing fem stays light.
KERNEL = "numba" if (importlib.util.find_spec("numba") is not None
                     and os.environ.get("FEM_KERNEL", "auto").lower() != "numpy") else "numpy"


def available() -> bool:
    """True when the compiled kernel is in use (numba importable, not switched off)."""
    return KERNEL == "numba"


def _q1p0_loop(u, dofs, dNdX, dV, volume, kcd, mu, kappa, p_t, use_p_t, matrix,
               fe, Ke, b, Jbar, psi_e):
    """The loop over elements and Gauss points (compiled by numba when available).

    Fills ``fe``, ``Ke`` (when ``matrix``), ``b``, ``Jbar`` and the element energies
    ``psi_e`` in place; returns 0, or 1 + the index of the first element with a
    det F <= 0 or not finite.
    """
    ne, ng = dV.shape
    two3 = 2.0 / 3.0
    F = np.empty(4)
    g = np.empty(4)
    P = np.empty(4)
    A = np.empty((4, 4))
    AN = np.empty((4, 2, 4))
    ue = np.empty(8)
    for e in range(ne):
        for q in range(8):
            ue[q] = u[dofs[e, q]]
            fe[e, q] = 0.0
            b[e, q] = 0.0
        if matrix:
            for q in range(8):
                for r in range(8):
                    Ke[e, q, r] = 0.0
        vol = 0.0
        psi_sum = 0.0
        for gp in range(ng):
            w = dV[e, gp]
            for i in range(2):
                for J in range(2):
                    s = 1.0 if i == J else 0.0
                    for a in range(4):
                        s += ue[2 * a + i] * dNdX[e, gp, a, J]
                    F[2 * i + J] = s
            det = F[0] * F[3] - F[1] * F[2]
            if not (det > 0.0) or not np.isfinite(det):
                return 1 + e
            vol += det * w
            cof0, cof1, cof2, cof3 = F[3], -F[2], -F[1], F[0]
            inv = 1.0 / det
            g[0], g[1], g[2], g[3] = cof0 * inv, cof1 * inv, cof2 * inv, cof3 * inv
            I1 = F[0] * F[0] + F[1] * F[1] + F[2] * F[2] + F[3] * F[3] + 1.0
            c = mu * det ** (-two3)
            psi_sum += 0.5 * (c * I1 - 3.0 * mu) * w
            for m in range(4):
                P[m] = c * (F[m] - (I1 / 3.0) * g[m])
            for a in range(4):
                d0, d1 = dNdX[e, gp, a, 0], dNdX[e, gp, a, 1]
                fe[e, 2 * a] += w * (P[0] * d0 + P[1] * d1)
                fe[e, 2 * a + 1] += w * (P[2] * d0 + P[3] * d1)
                b[e, 2 * a] += w * (cof0 * d0 + cof1 * d1)
                b[e, 2 * a + 1] += w * (cof2 * d0 + cof3 * d1)
            if not matrix:
                continue
            w1, w2 = (2.0 / 9.0) * I1, I1 / 3.0
            for m in range(4):
                im, Jm = m // 2, m % 2
                for n in range(m, 4):
                    kn, Ln = n // 2, n % 2
                    v = w1 * g[m] * g[n] - two3 * (F[m] * g[n] + g[m] * F[n])
                    v += w2 * g[2 * im + Ln] * g[2 * kn + Jm]
                    if m == n:
                        v += 1.0
                    v *= c * w
                    A[m, n] = v
                    A[n, m] = v
            for m in range(4):
                for k in range(2):
                    for cn in range(4):
                        AN[m, k, cn] = (A[m, 2 * k] * dNdX[e, gp, cn, 0]
                                        + A[m, 2 * k + 1] * dNdX[e, gp, cn, 1])
            for a in range(4):
                d0, d1 = dNdX[e, gp, a, 0], dNdX[e, gp, a, 1]
                for i in range(2):
                    row = 2 * a + i
                    for cn in range(4):
                        for k in range(2):
                            col = 2 * cn + k
                            if col >= row:
                                Ke[e, row, col] += d0 * AN[2 * i, k, cn] + d1 * AN[2 * i + 1, k, cn]
        V = volume[e]
        jb = vol / V
        Jbar[e] = jb
        p = kappa * (jb - 1.0)
        psi_e[e] = psi_sum + 0.5 * kappa * (jb - 1.0) ** 2 * V
        for q in range(8):
            fe[e, q] += p * b[e, q]
        if matrix:
            pt = p_t[e] if use_p_t else p
            dpV = kappa / V
            for q in range(8):
                for r in range(q, 8):
                    v = Ke[e, q, r] + dpV * b[e, q] * b[e, r] + pt * kcd[e, q, r]
                    Ke[e, q, r] = v
                    Ke[e, r, q] = v
    return 0


@functools.cache
def _compiled():
    """The loop compiled by numba (once per process; numba caches the machine code)."""
    import numba

    return numba.njit(cache=True, nogil=True)(_q1p0_loop)


def q1p0_response(u: np.ndarray, dofs: np.ndarray, dNdX: np.ndarray, dV: np.ndarray,
                  volume: np.ndarray, kcd: np.ndarray, mu: float, kappa: float,
                  p_t: np.ndarray | None, matrix: bool):
    """Energy, element forces, stiffness, ``b`` and ``J_bar`` of the Q1/P0 substrate.

    Parameters
    ----------
    u : (n_dofs,) ndarray
        Nodal displacements, m.
    dofs, dNdX, dV, volume : ndarray
        The element geometry (:class:`fem.core.element.QuadGeometry`).
    kcd : (n_cells, 8, 8) ndarray
        ``int G^T (d cof F/dF) G dV`` per element, m^2 per m.
    mu, kappa : float
        Shear and bulk modulus, Pa.
    p_t : (n_cells,) ndarray or None
        The tangent's pressure (Pa) from the linearised dilatation; None: the current
        ``kappa (J_bar - 1)``.
    matrix : bool
        Also compute the element stiffnesses.

    Returns
    -------
    energy : float
        J/m.
    fe : (n_cells, 8) ndarray
        Element forces, N/m (volumetric part included).
    Ke : (n_cells, 8, 8) ndarray or None
        Element stiffnesses, N/m^2.
    b : (n_cells, 8) ndarray
        ``dv/du`` per element, m.
    Jbar : (n_cells,) ndarray
        Mean dilatation.

    Raises
    ------
    FloatingPointError
        When det F <= 0 (or is not finite) at a Gauss point.
    """
    ne = len(dV)
    fe = np.empty((ne, 8))
    b = np.empty((ne, 8))
    Ke = np.empty((ne, 8, 8)) if matrix else np.empty((1, 8, 8))
    Jbar = np.empty(ne)
    psi_e = np.empty(ne)
    use = p_t is not None
    flag = _compiled()(np.ascontiguousarray(u, dtype=float), dofs, dNdX, dV, volume, kcd,
                      float(mu), float(kappa), p_t if use else Jbar, use, bool(matrix),
                      fe, Ke, b, Jbar, psi_e)
    if flag:
        raise FloatingPointError(f"det F <= 0 in the substrate (element {flag - 1})")
    return float(psi_e.sum()), fe, (Ke if matrix else None), b, Jbar
