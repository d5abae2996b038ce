"""Compiled element kernel of the neo-Hookean continuum items (optional, numba).

One pass over the elements computes what the numpy kernel
(:func:`fem.core.element.element_response` with an item's pointwise law) builds in a dozen
array passes, for the two items that carry the substrate:

* the Q1/P0 substrate (:class:`fem.physics.solid.NearlyIncompressibleSolid`, both
  elements): ``F`` at each Gauss point, the isochoric neo-Hooke energy, stress and
  tangent, the element forces and stiffness, ``b = dv/du`` and the mean dilatation
  ``J_bar`` with its volumetric terms. The tangent's geometric pressure term
  ``p_t G^T (d cof F/dF) G dV`` is linear in the element's constant
  ``G^T (d cof F/dF) G dV`` (reference geometry only), which is precomputed once per mesh;
* the Prony overstress (:class:`fem.physics.viscoelastic.PronyOverstress`): the same
  isochoric law with the modulus ``mu_g`` plus the frozen history stress.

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

__all__ = ["KERNEL", "geometry_arrays", "overstress_response", "solid_response"]

#: Which kernel the continuum items run: ``"numba"`` (compiled) or ``"numpy"`` (the fallback).
#: numba itself is imported, and the loop compiled (or loaded from numba's cache), at the
#: first compiled evaluation, so importing fem stays light.
KERNEL = "numba" if (importlib.util.find_spec("numba") is not None
                     and os.environ.get("FEM_KERNEL", "auto").lower() != "numpy") else "numpy"


def geometry_arrays(geo) -> tuple:
    """``(dofs, dNdX, dV, volume)`` of a :class:`fem.core.element.QuadGeometry` as the
    kernel takes them (C-contiguous, ``dofs`` int64)."""
    return tuple(np.ascontiguousarray(a) for a in
                 (geo.dofs.astype(np.int64), geo.dNdX, geo.dV, geo.volume))


def _continuum_loop(u, dofs, dNdX, dV, volume, kcd, mu, kappa, p_t, use_p_t, volumetric,
                    Sh, history, matrix, fe, Ke, b, Jbar, psi_e):
    """The loop over elements and Gauss points (compiled by numba when available).

    The isochoric neo-Hooke law of modulus ``mu`` at every Gauss point; with ``history``
    the Prony overstress's frozen history stress ``Sh`` (n_cells, n_gauss, 4) adds
    ``Sh : (C - I) / 2`` to the energy, ``F Sh`` to the stress and ``delta_ik Sh_LJ`` to
    the tangent; with ``volumetric`` the element's mean dilatation ``J_bar``, its energy
    ``kappa/2 (J_bar - 1)^2 V``, the force ``p b`` and the tangent terms
    ``kappa/V b b^T + p_t kcd``. Fills ``fe``, ``Ke`` (when ``matrix``), ``b``, ``Jbar``
    (with ``volumetric``) and the element energies ``psi_e`` in place; returns 0, or
    1 + the index of the first element with a det F <= 0 or not finite.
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
            if volumetric:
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
            psi = 0.5 * (c * I1 - 3.0 * mu)
            for m in range(4):
                P[m] = c * (F[m] - (I1 / 3.0) * g[m])
            if history:
                s0, s1, s2, s3 = Sh[e, gp, 0], Sh[e, gp, 1], Sh[e, gp, 2], Sh[e, gp, 3]
                c01 = F[0] * F[1] + F[2] * F[3]
                psi += 0.5 * (s0 * (F[0] * F[0] + F[2] * F[2] - 1.0) + (s1 + s2) * c01
                              + s3 * (F[1] * F[1] + F[3] * F[3] - 1.0))
                P[0] += F[0] * s0 + F[1] * s2
                P[1] += F[0] * s1 + F[1] * s3
                P[2] += F[2] * s0 + F[3] * s2
                P[3] += F[2] * s1 + F[3] * s3
            psi_sum += psi * w
            for a in range(4):
                d0, d1 = dNdX[e, gp, a, 0], dNdX[e, gp, a, 1]
                fe[e, 2 * a] += w * (P[0] * d0 + P[1] * d1)
                fe[e, 2 * a + 1] += w * (P[2] * d0 + P[3] * d1)
                if volumetric:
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
                    v *= c
                    if history and im == kn:  # delta_ik Sh[2L + J]
                        v += Sh[e, gp, 2 * Ln + Jm]
                    v *= w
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
        if volumetric:
            V = volume[e]
            jb = vol / V
            Jbar[e] = jb
            p = kappa * (jb - 1.0)
            psi_sum += 0.5 * kappa * (jb - 1.0) ** 2 * V
            for q in range(8):
                fe[e, q] += p * b[e, q]
        psi_e[e] = psi_sum
        if matrix:
            pt = 0.0
            dpV = 0.0
            if volumetric:
                pt = p_t[e] if use_p_t else kappa * (Jbar[e] - 1.0)
                dpV = kappa / volume[e]
            for q in range(8):
                for r in range(q, 8):
                    v = Ke[e, q, r]
                    if volumetric:
                        v += dpV * b[e, q] * b[e, r] + pt * kcd[e, q, r]
                    Ke[e, q, r] = v
                    Ke[e, r, q] = v
    return 0


@functools.cache
def _compiled():
    """The loop compiled by numba (once per process; numba caches the machine code)."""
    import numba

    return numba.njit(cache=True, nogil=True)(_continuum_loop)


def _run(u, arrays, kcd, mu, kappa, p_t, Sh, volumetric, matrix, what):
    dofs, dNdX, dV, volume = arrays
    ne = len(dV)
    fe = np.empty((ne, 8))
    b = np.empty((ne, 8)) if volumetric else np.empty((1, 8))
    Ke = np.empty((ne, 8, 8)) if matrix else np.empty((1, 8, 8))
    Jbar = np.empty(ne) if volumetric else np.empty(1)
    psi_e = np.empty(ne)
    flag = _compiled()(np.ascontiguousarray(u, dtype=float), dofs, dNdX, dV, volume,
                       kcd if kcd is not None else np.empty((1, 8, 8)), float(mu),
                       float(kappa), p_t if p_t is not None else Jbar, p_t is not None,
                       volumetric, Sh if Sh is not None else np.empty((1, 1, 4)),
                       Sh is not None, bool(matrix), fe, Ke, b, Jbar, psi_e)
    if flag:
        raise FloatingPointError(f"det F <= 0 in the {what} (element {flag - 1})")
    return float(psi_e.sum()), fe, (Ke if matrix else None), b, Jbar


def solid_response(u: np.ndarray, arrays: tuple, kcd: np.ndarray, mu: float, kappa: float,
                   p_t: np.ndarray | None, matrix: bool):
    """Energy, element forces, stiffness, ``b`` and ``J_bar`` of the Q1/P0 substrate.

    Parameters
    ----------
    u : (n_dofs,) ndarray
        Nodal displacements, m.
    arrays : tuple
        The element geometry ``(dofs, dNdX, dV, volume)``
        (:class:`fem.core.element.QuadGeometry`), C-contiguous, ``dofs`` int64.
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
    return _run(u, arrays, kcd, mu, kappa, p_t, None, True, matrix, "substrate")


def overstress_response(u: np.ndarray, arrays: tuple, mu_g: float, Sh: np.ndarray,
                        matrix: bool):
    """Energy (J/m), element forces (N/m) and stiffnesses (N/m^2, None unless ``matrix``)
    of the Prony overstress's incremental potential ``Sh : (C - I)/2 + mu_g psi1(F)``
    (:class:`fem.physics.viscoelastic.PronyOverstress`), with the frozen history stress
    ``Sh`` (n_cells, n_gauss, 4) in Pa and ``mu_g`` in Pa; ``arrays`` as in
    :func:`solid_response`. Raises ``FloatingPointError`` where det F <= 0."""
    energy, fe, Ke, _, _ = _run(u, arrays, None, mu_g, 0.0, None,
                                np.ascontiguousarray(Sh, dtype=float), False, matrix,
                                "viscous overstress")
    return energy, fe, Ke
