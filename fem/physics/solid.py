"""Substrate item: incompressible neo-Hookean solid with Q1/P0 mean dilatation.

Total Lagrangian, plane strain. Per element the potential is

.. math:: \\Pi_e = \\int_{\\Omega_e} \\psi_{iso}(F)\\, dV + V_e\\, U(\\bar J),
   \\qquad \\bar J = v_e / V_e = \\frac{1}{V_e}\\int_{\\Omega_e} J\\, dV,

which is the Hu-Washizu u-p-J formulation with element-constant pressure and
dilatation condensed out (Simo-Taylor-Pister 1985; FElupe's
``SolidBodyNearlyIncompressible``): full 2 x 2 integration, no hourglass modes,
no volumetric locking. The hydrostatic stress is ``p = U'(J_bar)``.

The residual is the exact gradient of the potential. In the tangent's geometric term
``p d(cof F)/dF`` the pressure is taken from the *linearised* dilatation update
``J_bar = (v_k + h_k . (u - u_k)) / V`` from the previous tangent evaluation ``u_k``
(as FElupe's three-field state update). It equals the exact ``U'(v/V)`` at convergence
(quadratic convergence is kept) but stays bounded in the early iterations of a large
increment, where the second-order volume error of a big step would otherwise give a
huge pressure and an indefinite tangent.
"""

from __future__ import annotations

import numpy as np

from fem.core.element import QuadGeometry, element_response, quad_geometry
from fem.core.items import Evaluation, Item
from fem.core.mesh import Mesh
from fem.physics import continuum_kernel
from fem.physics.hourglass import HourglassControl
from fem.physics.material import (
    CofactorDerivative,
    cofactor,
    determinant,
    log_strain_xx,
    neo_hooke_isochoric,
    volumetric,
)

__all__ = ["ELEMENTS", "NearlyIncompressibleSolid", "ReducedIntegrationSolid", "make_solid"]

#: Substrate elements of ``[mesh] element``: name -> description.
ELEMENTS = {
    "q1p0": "Q1/P0 mean dilatation, 2 x 2 Gauss points (default)",
    "q1p0r": "Q1/P0-R: 1 Gauss point, constant pressure, hourglass control (CPE4RH analogue)",
}


class NearlyIncompressibleSolid(Item):
    """Q1/P0 neo-Hookean substrate item.

    Parameters
    ----------
    mesh : Mesh
        The substrate mesh.
    shear_modulus : float
        mu in Pa.
    bulk_modulus : float
        kappa in Pa (incompressibility penalty; kappa/mu = 1e3 ... 1e4 gives
        volume changes of order p/kappa).
    """

    #: quadrature rule of the substrate cells (see :func:`fem.core.element.quad_geometry`)
    rule = "2x2"
    element = "q1p0"

    def __init__(self, mesh: Mesh, shear_modulus: float, bulk_modulus: float):
        self.mesh = mesh
        self.mu = float(shear_modulus)
        self.kappa = float(bulk_modulus)
        self.geometry: QuadGeometry = quad_geometry(mesh.points, mesh.cells, self.rule)
        self.n_dofs = mesh.n_dofs
        self._lin = None  # (u_e, v, h) of the last tangent evaluation
        self._lin_source = None
        self._committed = None
        #: which element kernel evaluates the substrate ("numba" or "numpy"; see
        #: :mod:`fem.physics.continuum_kernel`)
        self.kernel = continuum_kernel.KERNEL
        self._kcd = None  # int G^T (d cof F/dF) G dV per element (compiled kernel)
        self._arrays = None

    # -- item interface -------------------------------------------------------------
    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """Element-block DOF pairs (n_cells * 64 each)."""
        d = self.geometry.dofs
        rows = np.repeat(d[:, :, None], 8, axis=2)
        cols = np.repeat(d[:, None, :], 8, axis=1)
        return rows.ravel(), cols.ravel()

    def commit(self, u: np.ndarray) -> None:
        """Linearise the dilatation about the converged state."""
        if self._lin is None or self._lin_source is not u:
            self.evaluate(u, matrix=True)
        self._committed = self._lin

    def revert(self) -> None:
        """Back to the linearisation of the last converged state (after a cutback)."""
        self._lin = self._committed

    def deformation_gradient(self, u: np.ndarray) -> np.ndarray:
        """Flattened F at all Gauss points, shape (n_cells, 4, 4)."""
        return self.geometry.deformation_gradient(u)

    def min_det_F(self, u: np.ndarray) -> float:
        """Smallest det F over all Gauss points."""
        return float(determinant(self.deformation_gradient(u)).min())

    def evaluate(self, u: np.ndarray, matrix: bool = True) -> Evaluation:
        """Energy, residual and tangent of the substrate, vectorised over all cells."""
        if self.kernel == "numba":
            return self._evaluate_compiled(u, matrix)
        geo = self.geometry
        vol: dict[str, np.ndarray] = {}  # the element-level (mean dilatation) terms
        res = element_response(geo, u, self._law(u, vol), matrix)
        b = vol["b"]
        fe = res.forces + vol["p"][:, None] * b
        energy = res.energy + float((vol["U"] * geo.volume).sum())
        vector = geo.assemble(fe, self.n_dofs)
        if not matrix:
            return Evaluation(energy, vector)
        Ke = res.stiffness
        Ke += (vol["dp"] / geo.volume)[:, None, None] * b[:, :, None] * b[:, None, :]
        return Evaluation(energy, vector, Ke.ravel())

    @property
    def kernel_arrays(self) -> tuple:
        """The geometry as the compiled kernel takes it (built at the first use; the
        Prony item on this substrate shares it)."""
        if self._arrays is None:
            self._arrays = continuum_kernel.geometry_arrays(self.geometry)
        return self._arrays

    def _evaluate_compiled(self, u: np.ndarray, matrix: bool) -> Evaluation:
        """:meth:`evaluate` by the compiled kernel (the same terms, one pass)."""
        geo = self.geometry
        if self._kcd is None:
            ne, ng = geo.dV.shape
            cd = np.broadcast_to(CofactorDerivative, (ne, ng, 4, 4))
            self._kcd = np.ascontiguousarray(geo.element_stiffness(cd))
        p_t = None
        if matrix:
            ue = u[geo.dofs]
            if self._lin is not None:
                ue0, v0, b0 = self._lin
                dv = np.einsum("ei,ei->e", b0, ue - ue0)
                p_t = volumetric((v0 + dv) / geo.volume, self.kappa)[1]
        energy, fe, Ke, b, Jbar = continuum_kernel.solid_response(
            u, self.kernel_arrays, self._kcd, self.mu, self.kappa, p_t, matrix)
        vector = geo.assemble(fe, self.n_dofs)
        if not matrix:
            return Evaluation(energy, vector)
        self._lin = (ue, Jbar * geo.volume, b)
        self._lin_source = u
        return Evaluation(energy, vector, Ke.ravel())

    def _law(self, u: np.ndarray, vol: dict):
        """The substrate's pointwise law for :func:`fem.core.element.element_response`:
        the isochoric neo-Hooke stress and, in the tangent, the geometric term
        ``p_t d(cof F)/dF`` of the linearised pressure (module notes). It guards
        det F > 0 and leaves the element terms ``U``, ``p``, ``dp`` (of ``J_bar``) and
        ``b = dv/du`` in ``vol``; with the tangent it moves the linearisation to ``u``."""
        geo = self.geometry

        def law(F, tangent):
            J = determinant(F)
            if np.any(J <= 0) or not np.all(np.isfinite(J)):
                raise FloatingPointError("det F <= 0 in the substrate")
            psi, P, A = neo_hooke_isochoric(F, self.mu, tangent=tangent)
            Jbar = (J * geo.dV).sum(axis=1) / geo.volume
            vol["U"], vol["p"], vol["dp"] = volumetric(Jbar, self.kappa)
            vol["b"] = b = geo.element_forces(cofactor(F))  # dv/du
            if not tangent:
                return psi, P, A
            ue = u[geo.dofs]
            if self._lin is None:
                p_t = vol["p"]
            else:
                ue0, v0, b0 = self._lin
                dv = np.einsum("ei,ei->e", b0, ue - ue0)
                p_t = volumetric((v0 + dv) / geo.volume, self.kappa)[1]
            self._lin = (ue, Jbar * geo.volume, b)
            self._lin_source = u
            return psi, P, A + p_t[:, None, None, None] * CofactorDerivative

        return law

    # -- results ---------------------------------------------------------------------
    def energies(self, u: np.ndarray) -> dict[str, float]:
        """Strain energy of the substrate (J/m) and its hourglass part (0 for Q1/P0)."""
        return {"strain": self.evaluate(u, matrix=False).energy, "hourglass": 0.0}

    def fields(self, u: np.ndarray) -> dict[str, np.ndarray]:
        """Cell fields: ``log_strain_xx`` (Gauss mean), ``pressure`` (-p, Pa), ``Jbar``."""
        F = self.deformation_gradient(u)
        dV = self.geometry.dV
        J = determinant(F)
        Jbar = (J * dV).sum(axis=1) / self.geometry.volume
        le = (log_strain_xx(F) * dV).sum(axis=1) / self.geometry.volume
        return {
            "log_strain_xx": le,
            "pressure": -self.kappa * (Jbar - 1.0),
            "Jbar": Jbar,
            "J_min": J.min(axis=1),
        }


class ReducedIntegrationSolid(NearlyIncompressibleSolid):
    """Q1/P0-R substrate: 1-point isochoric neo-Hooke, constant pressure, hourglass control.

    The analogue of Abaqus CPE4RH: the isochoric energy is integrated at the element
    centre only, the pressure is element-constant on the mean dilatation (in 2D the
    centre ``J`` is the exact ``v/V``, so the volumetric part is that of Q1/P0), and the
    two hourglass modes per element are held by the corotational, bending-exact
    stiffness of :class:`fem.physics.hourglass.HourglassControl`.

    Parameters
    ----------
    mesh : Mesh
        The substrate mesh.
    shear_modulus, bulk_modulus : float
        mu and kappa in Pa.
    hourglass_scale : float
        Multiplier of the hourglass stiffness (1: bending-exact).
    hourglass_modulus : float, optional
        Shear modulus in Pa that scales the hourglass stiffness (default ``mu``; with a
        Prony series the scene passes the instantaneous modulus, as Abaqus bases it on
        the initial elastic moduli).
    """

    rule = "centre"
    element = "q1p0r"

    def __init__(self, mesh: Mesh, shear_modulus: float, bulk_modulus: float,
                 hourglass_scale: float = 1.0, hourglass_modulus: float | None = None):
        super().__init__(mesh, shear_modulus, bulk_modulus)
        mu_hg = self.mu if hourglass_modulus is None else float(hourglass_modulus)
        self.hourglass = HourglassControl(mesh.points, mesh.cells, mu_hg, hourglass_scale)
        self._full = None  # 2 x 2 geometry, built on demand for corner det F checks

    def evaluate(self, u: np.ndarray, matrix: bool = True) -> Evaluation:
        """Centre-point solid plus hourglass energy, residual and tangent."""
        ev = super().evaluate(u, matrix)
        geo = self.geometry
        F = self.deformation_gradient(u)[:, 0, :]
        e_hg, f_hg, K_hg = self.hourglass.evaluate(u, F, geo.G[:, 0], matrix)
        ev.energy += float(e_hg.sum())
        ev.vector = ev.vector + geo.assemble(f_hg, self.n_dofs)
        if matrix:
            ev.matrix = ev.matrix + K_hg.ravel()
        return ev

    def energies(self, u: np.ndarray) -> dict[str, float]:
        """Strain energy (J/m, solid part incl. hourglass) and the hourglass energy."""
        F = self.deformation_gradient(u)[:, 0, :]
        e_hg = float(self.hourglass.evaluate(u, F, self.geometry.G[:, 0], False)[0].sum())
        return {"strain": NearlyIncompressibleSolid.evaluate(self, u, False).energy + e_hg,
                "hourglass": e_hg}

    def min_det_F(self, u: np.ndarray) -> float:
        """Smallest det F over the 2 x 2 Gauss points (the centre alone cannot see a
        corner inverted by an hourglass mode)."""
        if self._full is None:
            self._full = quad_geometry(self.mesh.points, self.mesh.cells, "2x2")
        return float(determinant(self._full.deformation_gradient(u)).min())


def make_solid(mesh: Mesh, shear_modulus: float, bulk_modulus: float, element: str = "q1p0",
               hourglass_scale: float = 1.0, hourglass_modulus: float | None = None):
    """The substrate item of ``element`` (a key of :data:`ELEMENTS`)."""
    if element == "q1p0":
        return NearlyIncompressibleSolid(mesh, shear_modulus, bulk_modulus)
    if element == "q1p0r":
        return ReducedIntegrationSolid(mesh, shear_modulus, bulk_modulus, hourglass_scale,
                                       hourglass_modulus)
    raise ValueError(f"[mesh] element must be one of {sorted(ELEMENTS)}, not {element!r}")
