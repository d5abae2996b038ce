"""Prony viscoelasticity item: finite-strain Simo (1987) update on the isochoric stress.

With the substrate item carrying the long-term modulus ``G_inf`` (``mu``), this item adds
the viscous overstress of the Prony terms ``(G_i, tau_i)`` (``prony.md`` section 7)::

    h_i^{n+1} = E_i h_i^n + gamma_i (S1^{n+1} - S1^n),  E_i = exp(-dt/tau_i),
    gamma_i = (1 - E_i) / (dt/tau_i),   S_visc = sum_i G_i h_i^{n+1},

where ``S1 = J^(-2/3) (I - I1/3 C^-1)`` is the unit-modulus isochoric PK2 stress. In an
increment the history is frozen, so ``S_visc = S_hist + mu_g S1(C)`` with
``S_hist = sum_i G_i (E_i h_i^n - gamma_i S1^n)`` and ``mu_g = sum_i G_i gamma_i``; that is
the gradient of the incremental potential ``S_hist : (C - I)/2 + mu_g psi1(F)``, whose
first Piola stress is ``F S_hist + mu_g P1`` and whose tangent is the exact algorithmic
one, ``delta_ik S_hist,LJ + mu_g A1``. All ``G_i = 0`` gives exactly zero.
History (``h_i``, ``S1^n`` per Gauss point, in-plane 2 x 2) is committed only on
converged increments.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fem.core.element import element_response
from fem.core.items import Evaluation, Item
from fem.physics import continuum_kernel
from fem.physics.material import neo_hooke_isochoric

__all__ = ["PronyOverstress", "read_prony"]


def read_prony(path: str | Path) -> dict:
    """Read a Prony material file (schema ``afmconfocal.prony/1``, SI units).

    Returns ``{"G_inf": Pa, "G": (N,) Pa, "tau": (N,) s}``; a tensile (``"E"``) fit is
    converted to shear moduli with ``G = E/3`` (incompressible).
    """
    try:
        d = json.loads(Path(path).read_text())
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not an afmconfocal.prony material file (binary)") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not an afmconfocal.prony material file (not JSON: "
                         f"{exc.msg}, line {exc.lineno})") from None
    if not isinstance(d, dict) or not str(d.get("schema", "")).startswith("afmconfocal.prony/"):
        raise ValueError(f"{path}: not an afmconfocal.prony material file")
    scale = 1.0 / 3.0 if d.get("modulus", "G") == "E" else 1.0
    try:
        modes = d.get("modes", [])
        out = {"G_inf": float(d["G_inf_Pa"]) * scale,
               "G": np.array([float(m["G_Pa"]) for m in modes]) * scale,
               "tau": np.array([float(m["tau_s"]) for m in modes])}
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: a Prony material file needs G_inf_Pa and modes of "
                         f"G_Pa, tau_s ({type(exc).__name__}: {exc})") from None
    if not (np.all(np.isfinite(out["G"])) and np.all(out["tau"] > 0)
            and np.isfinite(out["G_inf"])):
        raise ValueError(f"{path}: a Prony material file needs finite G_Pa and tau_s > 0")
    return out


def _S1(F, P1):
    """In-plane unit-modulus PK2 ``F^-1 P1`` (flattened 2 x 2)."""
    J = F[..., 0] * F[..., 3] - F[..., 1] * F[..., 2]
    i00, i01, i10, i11 = F[..., 3] / J, -F[..., 1] / J, -F[..., 2] / J, F[..., 0] / J
    return np.stack([i00 * P1[..., 0] + i01 * P1[..., 2], i00 * P1[..., 1] + i01 * P1[..., 3],
                     i10 * P1[..., 0] + i11 * P1[..., 2], i10 * P1[..., 1] + i11 * P1[..., 3]],
                    axis=-1)


class PronyOverstress(Item):
    """Viscous overstress of a Prony series on the substrate's Gauss points.

    Parameters
    ----------
    solid : fem.physics.solid.NearlyIncompressibleSolid
        The substrate item (geometry and deformation gradient are shared).
    G, tau : array_like
        Prony moduli in Pa and relaxation times in s.
    """

    def __init__(self, solid, G, tau):
        self.solid = solid
        self.G = np.asarray(G, dtype=float)
        self.tau = np.asarray(tau, dtype=float)
        shape = solid.geometry.dV.shape + (4,)
        self.h = np.zeros((len(self.G),) + shape)
        self.S1_n = np.zeros(shape)
        self.time = self.t_n = 0.0
        self.n_dofs = solid.n_dofs

    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        return self.solid.pattern()

    def update(self, time: float) -> None:
        self.time = float(time)

    def _weights(self):
        dt = self.time - self.t_n
        x = dt / self.tau
        E = np.exp(-x)
        with np.errstate(invalid="ignore", divide="ignore"):
            gam = np.where(x > 1e-6, -np.expm1(-x) / np.where(x > 0, x, 1.0), 1 - x / 2)
        return E, gam

    def _history_stress(self):
        E, gam = self._weights()
        S = np.tensordot(self.G * E, self.h, axes=1) - (self.G * gam).sum() * self.S1_n
        return S, float((self.G * gam).sum())

    def evaluate(self, u: np.ndarray, matrix: bool = True) -> Evaluation:
        geo = self.solid.geometry
        if self.solid.kernel == "numba":  # the substrate's kernel (continuum_kernel)
            Sh, mu_g = self._history_stress()
            energy, fe, Ke = continuum_kernel.overstress_response(
                u, self.solid.kernel_arrays, mu_g, Sh, matrix)
            vector = geo.assemble(fe, self.n_dofs)
            return Evaluation(energy, vector, Ke.ravel() if matrix else None)
        res = element_response(geo, u, self._law(), matrix)
        vector = geo.assemble(res.forces, self.n_dofs)
        if not matrix:
            return Evaluation(res.energy, vector)
        return Evaluation(res.energy, vector, res.stiffness.ravel())

    def _law(self):
        """The incremental overstress law with the history frozen
        (:data:`fem.core.element.PointLaw`): ``psi = S_hist : (C - I)/2 + mu_g psi1``,
        ``P = F S_hist + mu_g P1``, ``A = delta_ik S_hist,LJ + mu_g A1``."""
        Sh, mu_g = self._history_stress()

        def law(F, tangent):
            psi1, P1, A1 = neo_hooke_isochoric(F, 1.0, tangent=tangent)
            # F S_hist (flattened 2 x 2 products) and the potential S_hist : (C - I) / 2
            FS = np.stack([F[..., 0] * Sh[..., 0] + F[..., 1] * Sh[..., 2],
                           F[..., 0] * Sh[..., 1] + F[..., 1] * Sh[..., 3],
                           F[..., 2] * Sh[..., 0] + F[..., 3] * Sh[..., 2],
                           F[..., 2] * Sh[..., 1] + F[..., 3] * Sh[..., 3]], axis=-1)
            C = np.stack([F[..., 0]**2 + F[..., 2]**2,
                          F[..., 0] * F[..., 1] + F[..., 2] * F[..., 3],
                          F[..., 0] * F[..., 1] + F[..., 2] * F[..., 3],
                          F[..., 1]**2 + F[..., 3]**2], axis=-1)
            C[..., 0] -= 1.0
            C[..., 3] -= 1.0
            psi = 0.5 * (Sh * C).sum(-1) + mu_g * psi1
            P = FS + mu_g * P1
            if not tangent:
                return psi, P, None
            A = mu_g * A1
            # delta_ik S_LJ: A[2i+J, 2k+L] += delta_ik Sh[2L+J]
            for i in range(2):
                for J in range(2):
                    for L in range(2):
                        A[..., 2 * i + J, 2 * i + L] += Sh[..., 2 * L + J]
            return psi, P, A

        return law

    def commit(self, u: np.ndarray) -> None:
        """h_i <- E_i h_i + gamma_i (S1 - S1_n); S1_n <- S1."""
        F = self.solid.deformation_gradient(u)
        _, P1, _ = neo_hooke_isochoric(F, 1.0, tangent=False)
        S1 = _S1(F, P1)
        E, gam = self._weights()
        dS = S1 - self.S1_n
        self.h = E[:, None, None, None] * self.h + gam[:, None, None, None] * dS[None]
        self.S1_n = S1
        self.t_n = self.time
