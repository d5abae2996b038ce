"""Synthetic approach curves with known modulus, written independently of the fitter's models.

The force laws here are the textbook closed forms, coded separately from
:mod:`afmconfocal.indentation.models` (the exact sphere from its parametric form δ(a),
F(a) tabulated densely, not by Newton inversion; the bottom effect with the published
ν = 0.5 coefficients of Dimitriadis et al. 2002, not from α₀, β₀), so a fit of these
curves checks the fitter against a forward model it was not built from.

The lever is in series with the sample: at measured height h the tip is at
z = h + F/k and the indentation is δ = z_c − z; h(δ) = z_c − δ − F(δ)/k is monotone, so
δ(h) on a uniform height grid is interpolated from a fine δ grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SynthApproach", "approach_curve", "reference_force"]

#: Published ν = 0.5 bottom-effect coefficients (Dimitriadis et al. 2002, eqs. 12, 13).
DIMITRIADIS_05 = {True: (1.133, 1.283, 0.769, 0.0975), False: (0.884, 0.781, 0.386, 0.0048)}


@dataclass(frozen=True)
class SynthApproach:
    """One synthetic approach (SI units).

    Attributes
    ----------
    height_m, force_N : array
        Measured height (far → near, decreasing) and force with noise and tilt.
    spring_constant : float
        N/m.
    contact_point_m : float
        True tip position of the undeformed surface, m.
    E_Pa : float
        True Young's modulus, Pa.
    indentation_max_m : float
        Largest indentation, m.
    noise_N : float
        Standard deviation of the added force noise, N.
    """

    height_m: np.ndarray
    force_N: np.ndarray
    spring_constant: float
    contact_point_m: float
    E_Pa: float
    indentation_max_m: float
    noise_N: float = 0.0


def reference_force(delta: np.ndarray, *, E: float, nu: float, model: str, radius: float = 0.0,
                    half_angle: float = 0.0, thickness: float | None = None,
                    bonded: bool = True) -> np.ndarray:
    """Force F(δ), N, of the closed-form models (0 for δ ≤ 0).

    ``model``: ``hertz``, ``sneddon_sphere``, ``cone`` or ``flat_punch``;
    ``thickness`` (m, ν = 0.5 only) applies the published bottom-effect series.
    """
    d = np.maximum(np.asarray(delta, dtype=float), 0.0)
    es = E / (1 - nu * nu)
    if model == "hertz":
        F = 4 / 3 * es * np.sqrt(radius) * d**1.5
    elif model == "sneddon_sphere":
        x = np.linspace(0.0, 0.99, 200_001)
        dd = 0.5 * x * np.log((1 + x) / (1 - x)) * radius
        ff = 0.5 * es * radius**2 * ((x * x + 1) * np.log((1 + x) / (1 - x)) - 2 * x)
        if d.max(initial=0.0) > dd[-1]:
            raise ValueError("indentation beyond a = 0.99 R")
        F = np.interp(d, dd, ff)
    elif model == "cone":
        F = 2 / np.pi * es * np.tan(half_angle) * d**2
    elif model == "flat_punch":
        F = 2 * es * radius * d
    else:
        raise ValueError(f"unknown model {model!r}")
    if thickness is not None:
        if nu != 0.5:
            raise ValueError("the published bottom-effect coefficients are for ν = 0.5")
        c = DIMITRIADIS_05[bonded]
        chi = np.sqrt(radius * d) / thickness
        F = F * (1 + c[0] * chi + c[1] * chi**2 + c[2] * chi**3 + c[3] * chi**4)
    return F


def approach_curve(rng: np.random.Generator, *, E: float = 10e3, nu: float = 0.5,
                   model: str = "hertz", radius: float = 5e-6, half_angle: float = 0.3,
                   thickness: float | None = None, bonded: bool = True,
                   spring_constant: float = 0.05, contact_point: float = 20e-6,
                   depth: float = 1e-6, baseline_length: float = 3e-6, points: int = 1000,
                   noise_rel: float = 0.005, tilt_N_per_m: float = 0.0,
                   offset_N: float = 0.0) -> SynthApproach:
    """An approach curve of known E, contact point and noise.

    Parameters
    ----------
    rng : numpy.random.Generator
        Noise source.
    E, nu : float
        Young's modulus (Pa) and Poisson ratio.
    model, radius, half_angle, thickness, bonded
        Force law (see :func:`reference_force`); m, rad, m.
    spring_constant : float
        N/m.
    contact_point : float
        Tip position of the surface, m.
    depth : float
        Largest indentation, m.
    baseline_length : float
        Height travel before the contact, m.
    points : int
        Points on the approach.
    noise_rel : float
        Gaussian force noise, relative to the largest force.
    tilt_N_per_m, offset_N : float
        Baseline tilt (force per height) and offset.
    """
    kw = dict(E=E, nu=nu, model=model, radius=radius, half_angle=half_angle,
              thickness=thickness, bonded=bonded)
    dfine = np.linspace(0.0, depth, 20_001)
    ffine = reference_force(dfine, **kw)
    hfine = contact_point - dfine - ffine / spring_constant
    h_end = hfine[-1]
    h = np.linspace(contact_point + baseline_length, h_end, points)
    delta = np.interp(-h, -hfine, dfine, left=0.0)
    delta[h >= contact_point] = 0.0
    F = reference_force(delta, **kw)
    sigma = noise_rel * float(F.max())
    Fm = F + offset_N + tilt_N_per_m * (h - h[0]) + sigma * rng.standard_normal(points)
    return SynthApproach(h, Fm, float(spring_constant), float(contact_point), float(E),
                         float(delta.max()), sigma)
