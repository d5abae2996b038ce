"""Cohesive item: contact-activated bilinear adhesion between the probe and the surface.

Each top-surface node ``i`` bonds when it first touches the probe (gap ``<= 0`` in a
converged state): its anchor ``s_i = R (x_i - c)/|x_i - c|`` is fixed in the probe frame.
The separation ``delta = x_i - (c + s_i)`` splits into the normal part
``delta_n = delta . n`` (``n = s_i / R``, opening > 0) and the shear part
``delta_s = delta . t``. The traction (Pa) is ``T_n = (1 - D) K <delta_n>``,
``T_s = (1 - D) K delta_s`` (compression is left to the probe contact), and the nodal
force is the traction times the reference tributary length.

Damage: max-stress initiation ``max(K <delta_n>, K |delta_s|) = sigma_max`` and linear
softening in ``delta_m = sqrt(<delta_n>^2 + delta_s^2)`` to ``delta_f``::

    D = delta_f (delta_max - delta_0) / (delta_max (delta_f - delta_0)),  0 <= D <= 1,

with the mode-mix dependent onset ``delta_0 = (sigma_max/K) delta_m / max(<delta_n>, |delta_s|)``.
``delta_max`` and ``D`` are history (committed only on convergence); ``D`` never decreases
and normal compression alone never damages. Optional viscous regularisation
(``eta`` in s): ``D_v = (eta D_v,n + dt D) / (eta + dt)`` is used in the traction. With
``reversible = true`` a failed node (``D = 1``) that touches the probe again re-bonds
with a fresh anchor. ``W_ad = sigma_max delta_f / 2``.

Choices the paper leaves open (:class:`MixedModeLaw`, ``[interface]`` keys, defaults =
the law above): ``shear_strength_ratio`` and ``shear_stiffness_ratio`` (tau_max/sigma_max,
K_ss/K_nn), ``initiation`` (max-stress or quadratic onset), ``evolution`` (softening to
``delta_f`` or to the Benzeggagh-Kenane energy, ``bk_exponent``, ``shear_fracture_ratio``),
``separation`` (Euclidean or stiffness-weighted effective separation) and
``compression_damage`` (may shear damage a node in normal compression).

Tangent options: ``consistent`` (central differences of the law, quadratic convergence
but a corner where a node starts to soften, which Newton may jump across back and
forth), ``secant`` (the damaged stiffness, positive but converging only linearly:
with ``K h / mu`` of 20-100 the rate is near 1) and ``implex`` (Oliver, Huespe and
Cante, CMAME 197 (2008) 1865: within an increment the damage is frozen at its linear
extrapolation from the last two committed increments, so the law is a smooth
potential with an exact, positive tangent; the implicit damage of the converged state
is committed as history, and an increment whose implicit damage differs from the
extrapolated one by more than ``implex_tolerance`` is cut back, and at the smallest
increment solved again with the implicit damage frozen, a fixed-point correction).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from fem.core.items import Evaluation, Item

__all__ = ["DEFAULT_LAW", "CohesiveInterface", "MixedModeLaw", "bilinear_traction",
           "effective_stiffness"]


@dataclass(frozen=True)
class MixedModeLaw:
    """Choices of the cohesive law the paper leaves open (``[interface]`` keys).

    The defaults are the law of the module docstring (equal strengths and stiffnesses,
    max-stress onset, linear softening to ``delta_f`` in the Euclidean separation, shear
    damages also under normal compression); with them the law's arithmetic is
    unchanged, operation for operation.

    Attributes
    ----------
    shear_strength_ratio : float
        tau_max / sigma_max (> 0).
    shear_stiffness_ratio : float
        K_ss / K_nn (> 0).
    initiation : {"max_stress", "quadratic"}
        Damage onset ``max(<T_n>/sigma, |T_s|/tau) = 1`` (Abaqus MAXS) or
        ``(<T_n>/sigma)^2 + (T_s/tau)^2 = 1`` (QUADS), with the undamaged tractions.
    evolution : {"displacement", "bk"}
        Linear softening to the effective separation ``delta_f`` whatever the mode mix
        (mode I energy ``sigma delta_f / 2``, mode II ``tau delta_f / 2``), or to the
        separation that releases the Benzeggagh-Kenane energy
        ``G_c = G_Ic + (G_IIc - G_Ic) B^eta`` (``B = G_II / (G_I + G_II)`` the energy mode
        mix of the current separation, ``G_Ic = sigma delta_f / 2 = W_ad``).
    bk_exponent : float
        eta of the BK law (``evolution = "bk"``).
    shear_fracture_ratio : float
        G_IIc / G_Ic (``evolution = "bk"``).
    separation : {"euclidean", "weighted"}
        Effective separation ``sqrt(<d_n>^2 + d_s^2)`` (Abaqus) or the stiffness-weighted
        ``sqrt(<d_n>^2 + (K_ss/K_nn) d_s^2)`` (energy-equivalent: ``K delta_m^2 / 2`` is the
        elastic energy); the same unless ``shear_stiffness_ratio != 1``.
    compression_damage : bool
        Whether damage may grow while the node is in normal compression (``d_n < 0``,
        shear only): true (default) as Abaqus's cohesive surfaces; false freezes damage
        and the separation history of compressed nodes.
    """

    shear_strength_ratio: float = 1.0
    shear_stiffness_ratio: float = 1.0
    initiation: str = "max_stress"
    evolution: str = "displacement"
    bk_exponent: float = 2.0
    shear_fracture_ratio: float = 1.0
    separation: str = "euclidean"
    compression_damage: bool = True

    def __post_init__(self):
        for key in ("shear_strength_ratio", "shear_stiffness_ratio", "bk_exponent",
                    "shear_fracture_ratio"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"[interface] {key} must be a positive number, not {v!r}")
        for key, allowed in (("initiation", ("max_stress", "quadratic")),
                             ("evolution", ("displacement", "bk")),
                             ("separation", ("euclidean", "weighted"))):
            if getattr(self, key) not in allowed:
                raise ValueError(f"[interface] {key} must be one of {list(allowed)}, "
                                 f"not {getattr(self, key)!r}")
        if not isinstance(self.compression_damage, (bool, np.bool_)):
            raise ValueError("[interface] compression_damage must be true or false, not "
                             f"{self.compression_damage!r}")

    @classmethod
    def from_table(cls, table: dict) -> MixedModeLaw:
        """The law of an ``[interface]`` table (missing keys: defaults)."""
        return cls(**{f.name: table[f.name] for f in fields(cls) if f.name in table})

    @property
    def equal_stiffness(self) -> bool:
        """True when ``K delta_m^2 / 2`` is the elastic energy (``kbar = K`` exactly)."""
        return self.shear_stiffness_ratio == 1.0 or self.separation == "weighted"


DEFAULT_LAW = MixedModeLaw()


def effective_stiffness(dn, ds, K, law: MixedModeLaw = DEFAULT_LAW):
    """``kbar`` (N/m^3) with ``kbar delta_m^2 = K <d_n>^2 + K_ss d_s^2`` (K when equal)."""
    if law.equal_stiffness:
        return K
    dnp = np.maximum(dn, 0.0)
    Ks = K * law.shear_stiffness_ratio
    e = K * dnp**2 + Ks * ds**2
    m2 = dnp**2 + ds**2
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(m2 > 0, e / np.where(m2 > 0, m2, 1.0), K)


def bilinear_traction(dn, ds, dmax_n, D_n, Dv_n, sigma, delta_f, K, eta=0.0, dt=0.0,
                      law: MixedModeLaw = DEFAULT_LAW):
    """Bilinear mixed-mode traction with irreversible damage (pure, vectorised).

    Parameters
    ----------
    dn, ds : ndarray
        Normal (opening > 0) and shear separations in m.
    dmax_n, D_n, Dv_n : ndarray
        Committed maximum effective separation (m), damage and viscous damage.
    sigma, delta_f, K : float
        Normal strength (Pa), final separation (m) and initial normal stiffness (N/m^3).
    eta, dt : float
        Viscous regularisation time and increment in s.
    law : MixedModeLaw
        Shear-to-normal ratios, onset, evolution and compression choices.

    Returns
    -------
    Tn, Ts, psi, dmax, D, Dv : ndarray
        Tractions (Pa), energy per area (J/m^2, loading potential), trial history.
    """
    Ks = K * law.shear_stiffness_ratio
    dnp = np.maximum(dn, 0.0)
    dse = ds if law.separation == "euclidean" else ds * np.sqrt(law.shear_stiffness_ratio)
    dm = np.hypot(dnp, dse)
    d00 = sigma / K
    # ratio of the normal to the shear onset separation (1.0 exactly by default)
    rho = d00 / (sigma * law.shear_strength_ratio / Ks)
    if law.initiation == "max_stress":
        lead = np.maximum(dnp, np.abs(ds) if rho == 1.0 else np.abs(ds) * rho)
    else:
        lead = np.hypot(dnp, ds * rho)
    with np.errstate(invalid="ignore", divide="ignore"):
        d0 = np.where(lead > 0, d00 * dm / np.where(lead > 0, lead, 1.0), d00)
    kbar = effective_stiffness(dn, ds, K, law)
    if law.evolution == "displacement":
        df = np.maximum(delta_f, d0 * (1 + 1e-9))
    else:  # Benzeggagh-Kenane: linear softening that releases G_c(B)
        G1 = 0.5 * sigma * delta_f
        eI, eII = K * dnp**2, Ks * ds**2
        with np.errstate(invalid="ignore", divide="ignore"):
            B = np.where(eI + eII > 0, eII / np.where(eI + eII > 0, eI + eII, 1.0), 0.0)
        Gc = G1 + (law.shear_fracture_ratio * G1 - G1) * B**law.bk_exponent
        df = np.maximum(2.0 * Gc / (kbar * d0), d0 * (1 + 1e-9))
    dmax = np.maximum(dmax_n, dm)
    with np.errstate(invalid="ignore", divide="ignore"):
        Dt = np.where(dmax > d0, df * (dmax - d0) / (np.where(dmax > 0, dmax, 1.0) * (df - d0)),
                      0.0)
    D = np.maximum(np.clip(Dt, 0.0, 1.0), D_n)
    if not law.compression_damage:
        closed = dn < 0
        dmax = np.where(closed, dmax_n, dmax)
        D = np.where(closed, D_n, D)
    Dv = D if eta <= 0 or dt <= 0 else (eta * Dv_n + dt * D) / (eta + dt)
    Tn = (1 - Dv) * K * dnp
    Ts = (1 - Dv) * Ks * ds

    # loading potential along the softening curve, continued by the secant on unloading
    def phi(x):
        soft = 0.5 * kbar * d0**2 + kbar * d0 * (df * (x - d0) - 0.5 * (x**2 - d0**2)) / (df - d0)
        return np.where(x <= d0, 0.5 * kbar * x**2, np.where(x >= df, 0.5 * kbar * d0 * df, soft))

    sec = 0.5 * (1 - D) * kbar
    psi = np.where(dm >= dmax_n, phi(dm), phi(dmax_n) - sec * (dmax_n**2 - dm**2))
    return Tn, Ts, psi, dmax, D, Dv


class CohesiveInterface(Item):
    """Probe-substrate adhesion item (see the module docstring).

    Parameters
    ----------
    probe : fem.physics.contact.RigidCircleContact
        The probe item (nodes, tributary lengths, gaps, path).
    sigma_max, delta_f, stiffness : float
        Strength in Pa, final separation in m, initial stiffness K in N/m^3 (a scene's
        default K is in :class:`fem.problem.spec.InterfaceSpec`).
    reversible : bool
        Re-bond failed nodes that touch the probe again.
    viscosity : float
        Damage regularisation time eta in s (0: none).
    tangent : {"implex", "consistent", "secant"}
        ``implex`` (default): damage frozen at its extrapolation within an increment,
        exact positive tangent; ``consistent``: central differences of the law (includes
        the mode-mix dependence of the onset); ``secant``: the damaged stiffness
        ``(1 - D) K`` at softening nodes (positive definite, linear convergence).
    implex_tolerance : float
        Largest difference between the implicit and the extrapolated damage of a
        converged increment before it is cut back (implex only).
    law : MixedModeLaw, optional
        Shear ratios, onset, evolution and compression choices (default: the module
        docstring's law).
    """

    def __init__(self, probe, sigma_max: float, delta_f: float, stiffness: float,
                 reversible: bool = False, viscosity: float = 0.0,
                 tangent: str = "implex", implex_tolerance: float = 0.05,
                 law: MixedModeLaw = DEFAULT_LAW):
        self.probe = probe
        self.sigma, self.delta_f, self.K = float(sigma_max), float(delta_f), float(stiffness)
        self.law = law
        self.Ks = self.K * law.shear_stiffness_ratio
        self.reversible, self.eta = bool(reversible), float(viscosity)
        if tangent not in ("consistent", "secant", "implex"):
            raise ValueError("[interface] tangent must be 'consistent', 'secant' or "
                             f"'implex': {tangent!r}")
        self.tangent = tangent
        self.implex_tolerance = float(implex_tolerance)
        self._error = 0.0  # implex lag of the last checked state / implex_tolerance
        n = len(probe.nodes)
        self.A = probe.length
        self.dofs = probe.dofs
        self.n_dofs = probe.n_dofs
        self.bonded = np.zeros(n, dtype=bool)
        self.anchor = np.zeros((n, 2))
        self.dmax = np.zeros(n)
        self.D = np.zeros(n)
        self.Dv = np.zeros(n)
        self.D_prev = np.zeros(n)  # damage one commit earlier (implex extrapolation)
        self.fresh = np.zeros(n, dtype=bool)  # bonded at the last commit (implex)
        self.D_ex = np.zeros(n)
        self.dt_prev = 0.0
        self.time = self.t_n = 0.0
        self.dissipated = 0.0  # J/m, damage dissipation of committed increments
        self._trial = None

    @property
    def adhesion_energy(self) -> float:
        """W_ad = sigma_max delta_f / 2 in J/m^2."""
        return 0.5 * self.sigma * self.delta_f

    # -- item interface -------------------------------------------------------------
    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        return self.probe.pattern()

    def update(self, time: float) -> None:
        self.time = float(time)
        if self.tangent == "implex":
            dt = self.time - self.t_n
            rate = dt / self.dt_prev if self.dt_prev > 0 else 0.0
            self.D_ex = np.clip(self.D + (self.D - self.D_prev) * rate, self.D, 1.0)

    def correct(self, u: np.ndarray, small_step: bool = False) -> str:
        """Implex check of a converged state: compare its implicit damage with the
        frozen one. Within ``implex_tolerance``: ``"ok"`` (the lag is kept, as in
        implex). Beyond it: ``"reject"`` (cut back), or, once the increment is at the
        solver's minimum (``small_step``), freeze the implicit damage and return
        ``"corrected"`` so the solver solves the increment again (a fixed-point
        correction: e.g. a vanishing strength fails at once, as it must)."""
        self._error = 0.0
        if self.tangent != "implex" or not self.bonded.any():
            return "ok"
        d, n = self._separation(u)
        D = np.where(self.bonded & ~self.fresh, self._law(*self._components(d, n))[4], self.D_ex)
        self._error = float(np.abs(D - self.D_ex).max()) / self.implex_tolerance
        if self._error <= 1.0:
            return "ok"
        if not small_step:
            return "reject"
        self.D_ex = np.maximum(D, self.D)
        return "corrected"

    def step_error(self) -> float:
        """The implex damage lag of the last checked state over ``implex_tolerance``."""
        return self._error

    def revert(self) -> None:
        self._trial = None

    def _separation(self, u):
        x = self.probe.X + u[self.dofs]
        n = self.anchor / self.probe.radius
        d = x - (self.probe.centre + self.anchor)
        return d, n

    def _law(self, dn, ds):
        return bilinear_traction(dn, ds, self.dmax, self.D, self.Dv, self.sigma,
                                 self.delta_f, self.K, self.eta, self.time - self.t_n,
                                 self.law)

    @staticmethod
    def _components(d, n):
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)
        return (d * n).sum(1), (d * t).sum(1)

    def _damaged_stiffness(self, keep, d, n):
        """Per-node 2 x 2 stiffness ``keep K (H(dn) n n + t t)`` (``keep = 1 - D``)."""
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)
        dn = (d * n).sum(1)
        if self.Ks == self.K:
            return (keep * self.K)[:, None, None] * (
                (dn > 0)[:, None, None] * n[:, :, None] * n[:, None, :]
                + t[:, :, None] * t[:, None, :])
        return ((keep * self.K)[:, None, None] * (dn > 0)[:, None, None]
                * n[:, :, None] * n[:, None, :]
                + (keep * self.Ks)[:, None, None] * t[:, :, None] * t[:, None, :])

    def _traction(self, d, n):
        """Traction vectors (n, 2) in Pa and the law's outputs for separations ``d``."""
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)
        dn, ds = self._components(d, n)
        Tn, Ts, psi, dmax, D, Dv = self._law(dn, ds)
        if self.tangent == "implex":  # frozen extrapolated damage: a smooth potential
            k = (1 - self.D_ex) * self.K
            ks = k if self.Ks == self.K else (1 - self.D_ex) * self.Ks
            dnp = np.maximum(dn, 0.0)
            # nodes bonded at the last commit have no damage history to extrapolate:
            # their first increment follows the implicit law (a bond that fails at once,
            # e.g. a vanishing strength, then carries no spurious traction)
            f = self.fresh
            Tn = np.where(f, Tn, k * dnp)
            Ts = np.where(f, Ts, ks * ds)
            e = (0.5 * k * (dnp**2 + ds**2) if self.Ks == self.K
                 else 0.5 * (k * dnp**2 + ks * ds**2))
            psi = np.where(f, psi, e)
        return Tn[:, None] * n + Ts[:, None] * t, psi, (dmax, D, Dv)

    def evaluate(self, u: np.ndarray, matrix: bool = True) -> Evaluation:
        """Cohesive energy, nodal forces and per-node 2 x 2 tangents (finite differences)."""
        vector = np.zeros(self.n_dofs)
        b = self.bonded
        nb = len(self.A)
        if not b.any():
            return Evaluation(0.0, vector, np.zeros(nb * 4) if matrix else None)
        d, n = self._separation(u)
        T, psi, _ = self._traction(d, n)
        T[~b] = 0.0
        f = self.A[:, None] * T
        vector[self.dofs.ravel()] = f.ravel()
        energy = float((self.A * psi)[b].sum())
        reaction = float(np.hypot(*f.sum(axis=0)))
        if not matrix:
            return Evaluation(energy, vector, reaction=reaction)
        Kn = np.zeros((nb, 2, 2))
        if self.tangent == "implex" and not (self.fresh & b).any():  # exact tangent
            Kn = self._damaged_stiffness(1 - self.D_ex, d, n)
            Kn *= (self.A * b)[:, None, None]
            return Evaluation(energy, vector, Kn.ravel(), reaction)
        eps = 1e-6 * max(self.sigma / self.K, 1e-3 * self.delta_f)
        for k in range(2):
            e = np.zeros(2)
            e[k] = eps
            Tp = self._traction(d + e, n)[0]
            Tm = self._traction(d - e, n)[0]
            Kn[:, :, k] = (Tp - Tm) / (2 * eps)
        if self.tangent == "secant":  # damaged stiffness at softening nodes: positive
            _, _, (_, D, Dv) = self._traction(d, n)
            soft = D > self.D
            Kn[soft] = self._damaged_stiffness(1 - Dv, d, n)[soft]
        Kn *= (self.A * b)[:, None, None]
        Kn = 0.5 * (Kn + np.swapaxes(Kn, 1, 2))  # symmetric part (the banded Cholesky)
        return Evaluation(energy, vector, Kn.ravel(), reaction)

    def commit(self, u: np.ndarray) -> None:
        """Commit damage history; bond nodes touching the probe (re-bond if reversible)."""
        b = self.bonded
        if b.any():
            d, n = self._separation(u)
            T, psi, (dmax, D, Dv) = self._traction(d, n)
            dD = np.where(b, D - self.D, 0.0)
            # energy released by the damage growth of this increment (secant estimate)
            kbar = effective_stiffness(*self._components(d, n), self.K, self.law)
            self.dissipated += float((self.A * dD * 0.5 * kbar * dmax**2).sum())
            self.dmax = np.where(b, dmax, self.dmax)
            self.D_prev = self.D.copy()
            self.D = np.where(b, D, self.D)
            self.Dv = np.where(b, Dv, self.Dv)
        g, nrm, _ = self.probe.gaps(u)
        touching = g <= 0
        new = touching & ~b
        if self.reversible:
            new |= touching & b & (self.D >= 1.0)
        # a node that was fresh followed the implicit law: its committed damage is what
        # the converged state used (so results read after the commit agree)
        self.D_ex = np.where(self.fresh, self.D, self.D_ex)
        self.fresh = new.copy()
        if new.any():
            self.bonded[new] = True
            self.anchor[new] = self.probe.radius * nrm[new]
            self.dmax[new] = self.D[new] = self.Dv[new] = self.D_prev[new] = 0.0
        self.dt_prev = self.time - self.t_n
        self.t_n = self.time

    # -- results ---------------------------------------------------------------------
    def nodal_forces(self, u: np.ndarray) -> np.ndarray:
        """Force of the probe on each top node through the cohesive bonds (N/m)."""
        if not self.bonded.any():
            return np.zeros((len(self.A), 2))
        d, n = self._separation(u)
        T = self._traction(d, n)[0]
        T[~self.bonded] = 0.0
        return -self.A[:, None] * T

    def line_force(self, u: np.ndarray) -> tuple[float, float]:
        """(lateral, normal) cohesive line forces on the substrate in N/m (as the probe's)."""
        f = self.nodal_forces(u)
        return float(f[:, 0].sum()), float(-f[:, 1].sum())

    def state(self) -> dict:
        """Committed per-node fields: ``bonded``, ``damage``."""
        return {"bonded": self.bonded.copy(), "damage": np.where(self.bonded, self.D, 0.0)}
