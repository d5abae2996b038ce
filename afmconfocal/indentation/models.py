"""Contact-mechanics force laws of an elastic half-space indented by a rigid probe (SI units).

Every model is linear in the Young's modulus: ``F = E/(1 − ν²) · G(δ)`` with a shape
function G (m²) of the indentation δ (m). Its derivative is Sneddon's stiffness relation
``dF/dδ = 2 a(δ) E/(1 − ν²)`` with the contact radius a, which gives the Jacobian of
the fits in :mod:`afmconfocal.indentation.fit` in closed form.

Models (key: geometry parameter):

* ``hertz`` (paraboloid of tip radius R): G = 4/3 √R δ^{3/2}, a = √(Rδ).
* ``sneddon_sphere`` (exact sphere of radius R, Sneddon 1965): parametric in a,
  δ = (a/2) ln((R+a)/(R−a)), G = ½[(a² + R²) ln((R+a)/(R−a)) − 2aR]; a(δ) by Newton.
* ``cone`` (half-opening angle α, rad): G = 2 tan α δ²/π, a = 2 tan α δ/π.
* ``flat_punch`` (cylinder of radius a): G = 2aδ.

The ``thickness`` option multiplies the sphere models by the bottom-effect series of
Dimitriadis et al. (2002) for a layer of thickness h on a rigid substrate, with
χ = √(Rδ)/h: F = F_Hertz (1 − 2α₀χ/π + 4α₀²χ²/π² − 8(α₀³ + 4π²β₀/15)χ³/π³
+ 16α₀(α₀³ + 3π²β₀/5)χ⁴/π⁴), α₀, β₀ of ν for a bonded or a sliding (not bonded) layer
(for ν = 0.5 the published polynomials are used: bonded 1 + 1.133χ + 1.283χ² +
0.769χ³ + 0.0975χ⁴, sliding 1 + 0.884χ + 0.781χ² + 0.386χ³ + 0.0048χ⁴; the general-ν χ⁴
term is taken positive, as in both published polynomials; χ ≲ 1 is the series' range).

The JKR approach of an adhesive contact (``jkr``) is in :func:`jkr_force`: F(δ) on
the stable branch for E and the work of adhesion W; it is not linear in E and is fitted
separately (:func:`afmconfocal.indentation.fit.fit_jkr_approach`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MODELS", "Geometry", "shape_function", "force", "contact_radius",
           "bottom_effect", "dimitriadis_coefficients", "sneddon_sphere_indentation",
           "jkr_force"]

#: Model keys and what their geometry parameter is.
MODELS = {
    "hertz": "paraboloid, tip radius R (m)",
    "sneddon_sphere": "sphere, radius R (m), exact Sneddon solution",
    "cone": "cone, half-opening angle (rad)",
    "flat_punch": "cylindrical flat punch, radius (m)",
}


@dataclass(frozen=True)
class Geometry:
    """Probe geometry and sample layer of a model.

    Attributes
    ----------
    model : str
        A key of :data:`MODELS`.
    radius_m : float
        Tip / sphere / punch radius, m (ignored by ``cone``).
    half_angle_rad : float
        Cone half-opening angle, rad (``cone`` only).
    thickness_m : float or None
        Layer thickness for the bottom-effect correction, m (sphere models only);
        None for a half-space.
    bonded : bool
        The layer is bonded to the rigid substrate (else it slides freely).
    """

    model: str = "hertz"
    radius_m: float = float("nan")
    half_angle_rad: float = float("nan")
    thickness_m: float | None = None
    bonded: bool = True

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"unknown indentation model {self.model!r}; known: "
                             f"{', '.join(MODELS)}")
        if self.model == "cone":
            if not (0 < self.half_angle_rad < np.pi / 2):
                raise ValueError(f"cone half-opening angle must be in (0, π/2) rad, got "
                                 f"{self.half_angle_rad!r}")
        elif not (np.isfinite(self.radius_m) and self.radius_m > 0):
            raise ValueError(f"model {self.model!r} needs a positive radius_m, got "
                             f"{self.radius_m!r} m")
        if self.thickness_m is not None:
            if self.model not in ("hertz", "sneddon_sphere"):
                raise ValueError(f"the bottom-effect correction (thickness_m) is for the "
                                 f"sphere models, not {self.model!r}")
            if not (self.thickness_m > 0):
                raise ValueError(f"thickness_m must be positive, got {self.thickness_m!r} m")


def sneddon_sphere_indentation(a_over_R: np.ndarray) -> np.ndarray:
    """δ/R of the exact sphere at contact radius a/R (0 ≤ a/R < 1)."""
    x = np.asarray(a_over_R, dtype=float)
    return 0.5 * x * np.log((1 + x) / (1 - x))


def _sphere_a(delta: np.ndarray, R: float) -> np.ndarray:
    """Contact radius a(δ) of the exact sphere, m (vectorised Newton on x = a/R)."""
    d = np.maximum(np.asarray(delta, dtype=float), 0.0) / R
    # Hertz start a = √(Rδ), kept inside (0, 1); δ(x) is convex, Newton from above converges
    x = np.minimum(np.sqrt(d), 1 - 1e-12)
    for _ in range(30):
        L = np.log((1 + x) / (1 - x))
        f = 0.5 * x * L - d
        df = 0.5 * L + x / (1 - x * x)
        step = np.divide(f, df, out=np.zeros_like(f), where=df > 0)
        x = np.clip(x - step, 0.0, 1 - 1e-12)
        if np.all(np.abs(step) <= 1e-14 * np.maximum(x, 1e-300)):
            break
    return x * R


def dimitriadis_coefficients(nu: float, bonded: bool = True) -> tuple[float, float]:
    """α₀, β₀ of the Dimitriadis et al. (2002) bottom-effect series at Poisson ratio ν."""
    if bonded:
        a0 = -(1.2876 - 1.4678 * nu + 1.3442 * nu**2) / (1 - nu)
        b0 = (0.6387 - 1.0277 * nu + 1.5164 * nu**2) / (1 - nu)
    else:
        a0 = -0.347 * (3 - 2 * nu) / (1 - nu)
        b0 = 0.056 * (5 - 2 * nu) / (1 - nu)
    return a0, b0


def bottom_effect(chi: np.ndarray, nu: float, bonded: bool = True
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The Dimitriadis factor P(χ) and its derivative dP/dχ (χ = √(Rδ)/h)."""
    if nu == 0.5:  # the published polynomials (Dimitriadis et al. 2002, eqs. 12 and 13)
        c1, c2, c3, c4 = (1.133, 1.283, 0.769, 0.0975) if bonded else (0.884, 0.781, 0.386,
                                                                      0.0048)
    else:
        a0, b0 = dimitriadis_coefficients(nu, bonded)
        pi = np.pi
        c1 = -2 * a0 / pi
        c2 = 4 * a0**2 / pi**2
        c3 = -8 / pi**3 * (a0**3 + 4 * pi**2 / 15 * b0)
        c4 = abs(16 * a0 / pi**4 * (a0**3 + 3 * pi**2 / 5 * b0))
    x = np.asarray(chi, dtype=float)
    p = 1 + x * (c1 + x * (c2 + x * (c3 + x * c4)))
    dp = c1 + x * (2 * c2 + x * (3 * c3 + x * 4 * c4))
    return p, dp


def contact_radius(delta: np.ndarray, geometry: Geometry) -> np.ndarray:
    """Contact radius a(δ), m, of the half-space model (0 for δ ≤ 0)."""
    d = np.maximum(np.asarray(delta, dtype=float), 0.0)
    g = geometry
    if g.model == "hertz":
        return np.sqrt(g.radius_m * d)
    if g.model == "sneddon_sphere":
        return _sphere_a(d, g.radius_m)
    if g.model == "cone":
        return 2 * np.tan(g.half_angle_rad) * d / np.pi
    return np.where(d > 0, g.radius_m, 0.0)


def shape_function(delta: np.ndarray, geometry: Geometry, nu: float = 0.5
                   ) -> tuple[np.ndarray, np.ndarray]:
    """G(δ) (m²) and dG/dδ (m) with F = E/(1 − ν²)·G; both 0 for δ ≤ 0.

    Parameters
    ----------
    delta : array
        Indentation δ, m (any shape).
    geometry : Geometry
        Model and probe.
    nu : float
        Sample Poisson ratio (used by the bottom-effect correction only).

    Returns
    -------
    G, dG : array
        Shape function and its derivative, same shape as ``delta``.
    """
    d = np.maximum(np.asarray(delta, dtype=float), 0.0)
    g = geometry
    a = contact_radius(d, g)
    if g.model == "hertz":
        G = 4.0 / 3.0 * np.sqrt(g.radius_m) * d**1.5
    elif g.model == "sneddon_sphere":
        R = g.radius_m
        x = np.minimum(a / R, 1 - 1e-12)
        # (1 + x²) ln((1+x)/(1−x)) − 2x = Σ_k 8k x^{2k+1}/(4k² − 1): the series below
        # x = 0.01, where the closed form loses digits to cancellation
        x2 = x * x
        series = x * x2 * (8 / 3 + x2 * (16 / 15 + x2 * (24 / 35 + x2 * 32 / 63)))
        with np.errstate(divide="ignore", invalid="ignore"):
            closed = (x2 + 1) * np.log((1 + x) / (1 - x)) - 2 * x
        G = 0.5 * R * R * np.where(x < 0.01, series, closed)
    elif g.model == "cone":
        G = 2 * np.tan(g.half_angle_rad) * d * d / np.pi
    else:
        G = 2 * g.radius_m * d
    dG = 2 * a
    if g.thickness_m is not None:
        chi = np.sqrt(g.radius_m * d) / g.thickness_m
        p, dp = bottom_effect(chi, nu, g.bonded)
        # dχ/dδ = χ/(2δ); G·dP/dχ·χ/(2δ) is finite at δ → 0 (G ~ δ^1.5)
        ratio = np.divide(G, d, out=np.zeros_like(G), where=d > 0)
        dG = dG * p + ratio * dp * chi / 2
        G = G * p
    return G, dG


def force(delta: np.ndarray, E: float | np.ndarray, geometry: Geometry, nu: float = 0.5
          ) -> np.ndarray:
    """Force F(δ) = E/(1 − ν²)·G(δ), N (0 for δ ≤ 0).

    Parameters
    ----------
    delta : array
        Indentation, m.
    E : float or array
        Young's modulus of the sample, Pa (broadcast against ``delta``).
    geometry : Geometry
        Model and probe.
    nu : float
        Sample Poisson ratio.
    """
    G, _ = shape_function(delta, geometry, nu)
    return np.asarray(E) / (1 - nu**2) * G


def jkr_force(delta: np.ndarray, E: float, W: float, *, radius: float, nu: float = 0.5
              ) -> np.ndarray:
    """JKR force of a rigid sphere on the stable branch at indentation δ, N.

    a(δ) solves δ = a²/R − √(2πWa/E*) (E* = E/(1 − ν²)) on the branch
    a ≥ a_po = (9πWR²/(8E*))^{1/3} (pull-off at fixed load); F = 4E*a³/(3R) −
    √(8πWE*a³). Points with δ below the pull-off indentation get the pull-off force.

    Parameters
    ----------
    delta : array
        Indentation, m (negative: tensile, probe above the undeformed surface).
    E, W : float
        Young's modulus (Pa) and work of adhesion (J/m²).
    radius : float
        Sphere radius R, m.
    nu : float
        Sample Poisson ratio.
    """
    from afmconfocal.adhesion import jkr

    es = E / (1 - nu**2)
    R = radius
    d = np.asarray(delta, dtype=float)
    a_po = jkr.pull_off_radius(R=R, E_star=es, W=W)
    a = np.maximum(np.sqrt(np.maximum(d, 0.0) * R), a_po)
    for _ in range(40):  # Newton on δ(a) − δ = 0, monotone for a ≥ a_po
        fa = jkr.indentation_from_radius(a, R=R, E_star=es, W=W) - d
        dfa = 2 * a / R - 0.5 * np.sqrt(2 * np.pi * W / (es * np.maximum(a, 1e-300)))
        step = np.divide(fa, dfa, out=np.zeros_like(fa), where=dfa > 0)
        a = np.maximum(a - step, a_po)
        if np.all(np.abs(step) <= 1e-13 * np.maximum(a, 1e-300)):
            break
    return jkr.force_from_radius(a, R=R, E_star=es, W=W)
