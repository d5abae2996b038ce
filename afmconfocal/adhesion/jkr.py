"""Closed-form JKR, DMT and Maugis relations for a sphere on an elastic half-space.

Notation (SI units throughout): ``R`` probe radius (m), ``E_star`` reduced
modulus E* (Pa) with ``K = 4/3·E*``, ``W`` work of adhesion (J/m²), ``F`` load
(N, negative = tensile), ``a`` contact radius (m), ``delta`` indentation (m,
positive into the sample).

* a³ = (R/K)·[F + 3πWR + √(6πWRF + (3πWR)²)] (stable, upper branch)
* δ(a) = a²/R − √(2πWa/E*),  F(a) = 4E*a³/(3R) − 2√(2πE*W a³)
* zero load: a0³ = 6πWR²/K, δ0 = a0²/(3R)
* load-controlled pull-off: a_c³ = a0³/4, δ_c = −a_c²/(3R), F_c = −(3/2)πWR
* two-point modulus: E* = 0.9532·F_ad/(√R·Δδ^{3/2}), Δδ = δ0 − δ_c
* Tabor μ_T = (R W²/(E*² z0³))^{1/3}, Maugis λ ≈ 1.16 μ_T
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "PULL_OFF_COEFFICIENTS",
    "TWO_POINT_CONSTANT",
    "contact_radius",
    "indentation_from_radius",
    "force_from_radius",
    "indentation_from_force",
    "zero_load_radius",
    "pull_off_radius",
    "zero_load_indentation",
    "pull_off_indentation",
    "pull_off_force",
    "work_of_adhesion",
    "two_point_modulus",
    "tabor_parameter",
    "maugis_lambda",
    "adhesion_regime",
]

#: F_ad = χ·π·W·R for each model name accepted by :func:`work_of_adhesion`.
PULL_OFF_COEFFICIENTS: dict[str, float] = {
    "jkr": 1.5,                # load-controlled JKR (soft lever)
    "jkr_displacement": 5.0 / 6.0,  # displacement-controlled JKR (rigid lever)
    "dmt": 2.0,
}

#: E* = TWO_POINT_CONSTANT · F_ad / (√R · Δδ^{3/2}) = (3/4)·((1 + 16^{1/3})/3)^{3/2}.
TWO_POINT_CONSTANT = 0.75 * ((1.0 + 16.0 ** (1.0 / 3.0)) / 3.0) ** 1.5


def _k(E_star: float) -> float:
    return 4.0 / 3.0 * E_star


def contact_radius(F, *, R: float, E_star: float, W: float):
    """Contact radius a(F) on the stable JKR branch, m.

    Parameters
    ----------
    F : float or array
        Load, N (tensile negative); loads below the pull-off −(3/2)πWR are clipped to it.
    R, E_star, W : float
        Radius (m), reduced modulus (Pa), work of adhesion (J/m²).
    """
    b = 3.0 * np.pi * W * R
    F = np.maximum(np.asarray(F, dtype=float), -0.5 * b)
    arg = np.maximum(2.0 * b * F + b * b, 0.0)
    return np.cbrt(R / _k(E_star) * (F + b + np.sqrt(arg)))


def indentation_from_radius(a, *, R: float, E_star: float, W: float):
    """Indentation δ(a) = a²/R − √(2πWa/E*), m."""
    a = np.asarray(a, dtype=float)
    return a * a / R - np.sqrt(2.0 * np.pi * W * a / E_star)


def force_from_radius(a, *, R: float, E_star: float, W: float):
    """Load F(a) = 4E*a³/(3R) − 2√(2πE*W a³), N."""
    a = np.asarray(a, dtype=float)
    return 4.0 * E_star * a**3 / (3.0 * R) - 2.0 * np.sqrt(2.0 * np.pi * E_star * W * a**3)


def indentation_from_force(F, *, R: float, E_star: float, W: float):
    """Indentation δ(F) on the stable (load-controlled) JKR branch, m (exact closed form)."""
    a = contact_radius(F, R=R, E_star=E_star, W=W)
    return indentation_from_radius(a, R=R, E_star=E_star, W=W)


def zero_load_radius(*, R: float, E_star: float, W: float) -> float:
    """a0 = (6πWR²/K)^{1/3}, m."""
    return float(np.cbrt(6.0 * np.pi * W * R * R / _k(E_star)))


def pull_off_radius(*, R: float, E_star: float, W: float) -> float:
    """Contact radius at load-controlled pull-off, a_c = a0/4^{1/3}, m."""
    return zero_load_radius(R=R, E_star=E_star, W=W) / np.cbrt(4.0)


def zero_load_indentation(*, R: float, E_star: float, W: float) -> float:
    """δ0 = a0²/(3R), m."""
    return zero_load_radius(R=R, E_star=E_star, W=W) ** 2 / (3.0 * R)


def pull_off_indentation(*, R: float, E_star: float, W: float) -> float:
    """δ_c = −a_c²/(3R), m (negative: the surface is pulled up)."""
    return -pull_off_radius(R=R, E_star=E_star, W=W) ** 2 / (3.0 * R)


def pull_off_force(W: float, *, R: float, model: str = "jkr") -> float:
    """Pull-off force F_ad = χ·πWR (positive), N; χ from :data:`PULL_OFF_COEFFICIENTS`."""
    return _coefficient(model) * np.pi * W * R


def work_of_adhesion(F_ad: float, *, R: float, model: str = "jkr") -> float:
    """Work of adhesion W = F_ad/(χπR), J/m².

    Parameters
    ----------
    F_ad : float
        Pull-off force, N (its magnitude is used).
    R : float
        Probe radius, m.
    model : {"jkr", "jkr_displacement", "dmt"}
        χ = 3/2 (load-controlled JKR), 5/6 (displacement-controlled JKR) or 2 (DMT).
    """
    return abs(float(F_ad)) / (_coefficient(model) * np.pi * R)


def _coefficient(model: str) -> float:
    try:
        return PULL_OFF_COEFFICIENTS[model]
    except KeyError:
        raise ValueError(f"unknown adhesion model {model!r}; "
                         f"known: {', '.join(PULL_OFF_COEFFICIENTS)}") from None


def two_point_modulus(F_ad: float, delta_delta: float, *, R: float) -> float:
    """Two-point JKR reduced modulus E* = 0.9532·F_ad/(√R·Δδ^{3/2}), Pa.

    Parameters
    ----------
    F_ad : float
        Pull-off force (positive), N.
    delta_delta : float
        δ0 − δ_ad: tip travel between the zero-force point and the pull-off point
        of the retract curve, m (positive).
    R : float
        Probe radius, m.
    """
    if not (delta_delta > 0 and F_ad > 0):
        return float("nan")
    return float(TWO_POINT_CONSTANT * F_ad / (np.sqrt(R) * delta_delta**1.5))


def tabor_parameter(*, R: float, W: float, E_star: float, z0: float = 0.3e-9) -> float:
    """Tabor parameter μ_T = (R W²/(E*² z0³))^{1/3} (dimensionless); z0 in m."""
    if not (W > 0 and E_star > 0):
        return float("nan")
    return float(np.cbrt(R * W * W / (E_star * E_star * z0**3)))


def maugis_lambda(tabor: float) -> float:
    """Maugis parameter λ ≈ 1.16 μ_T (Dugdale stress matched to Lennard-Jones)."""
    return 1.16 * float(tabor)


def adhesion_regime(lam: float) -> str:
    """Regime of the Maugis parameter ``lam``.

    ``"JKR"`` (λ ≥ 5), ``"DMT"`` (λ ≤ 0.1), ``"Maugis-Dugdale"`` between, ``"unknown"`` for NaN.
    """
    if not np.isfinite(lam):
        return "unknown"
    if lam >= 5.0:
        return "JKR"
    if lam <= 0.1:
        return "DMT"
    return "Maugis-Dugdale"
