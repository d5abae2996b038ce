"""The indentation modulus against the rheometer: E = 2(1 + ν)·G (= 3G for ν = 0.5).

The rheometer's Prony series gives the relaxation modulus G(t) = G∞ + Σ Gᵢ exp(−t/τᵢ).
The long-time value 3G∞ is the elastic limit; an indentation at a finite rate feels a
stiffer, partly relaxed material, compared here with 3·G(t_c) at the indentation's contact
time t_c (approach time from the contact point to the largest load): a first-order
measure of the rate (a ramp load averages G over (0, t_c), so 3·G(t_c) is a lower bound
of the rate-matched modulus).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from afmconfocal.indentation.curve import approach_arrays
from afmconfocal.io.records import Curve

__all__ = ["RheologyComparison", "compare_with_prony", "contact_time_s"]


@dataclass(frozen=True)
class RheologyComparison:
    """E from indentation beside 2(1 + ν)·G of the Prony fit (Pa, s; differences relative).

    Attributes
    ----------
    E_indentation_Pa : float
        Modulus from the indentation fits (e.g. the median over a map), Pa.
    E_from_G_inf_Pa : float
        2(1 + ν)·G∞, Pa.
    difference_G_inf : float
        E_indentation / E_from_G_inf − 1.
    contact_time_s : float
        Indentation contact time t_c, s (NaN when unknown).
    E_from_G_t_Pa : float
        2(1 + ν)·G(t_c), Pa (NaN without t_c).
    difference_G_t : float
        E_indentation / E_from_G_t − 1.
    """

    E_indentation_Pa: float
    E_from_G_inf_Pa: float
    difference_G_inf: float
    contact_time_s: float
    E_from_G_t_Pa: float
    difference_G_t: float

    def sentence(self) -> str:
        """The comparison in words, display units."""
        s = (f"E from indentation {self.E_indentation_Pa / 1e3:.3g} kPa against "
             f"3·G∞ = {self.E_from_G_inf_Pa / 1e3:.3g} kPa of the Prony fit: "
             f"{self.difference_G_inf:+.0%}")
        if np.isfinite(self.E_from_G_t_Pa):
            s += (f"; against 3·G(t_c) = {self.E_from_G_t_Pa / 1e3:.3g} kPa at the contact "
                  f"time t_c = {self.contact_time_s:.3g} s: {self.difference_G_t:+.0%}")
        return s + "."


def contact_time_s(curve: Curve, contact_point_m: float) -> float:
    """Approach time from the contact point (tip position, m) to the largest load, s."""
    h, f, k, _ = approach_arrays(curve)
    seg = curve.segments[curve.kinds.index("extend")]
    t = np.asarray(seg.time, dtype=float)
    z = h + f / k
    inside = np.flatnonzero(z <= contact_point_m)
    if inside.size == 0 or t.size != z.size:
        return float("nan")
    i_max = int(np.nanargmax(f))
    return float(max(t[i_max] - t[inside[0]], 0.0))


def compare_with_prony(E_Pa: float, prony: dict | str | Path, *, poisson_ratio: float = 0.5,
                       contact_time_s: float = float("nan")) -> RheologyComparison:
    """Compare an indentation modulus with a Prony fit (a ``fit.json`` path or its dict).

    Raises
    ------
    ValueError
        Not a Prony fit (from :func:`afmconfocal.rheology.export.read_fit_json`).
    """
    if not isinstance(prony, dict):
        from afmconfocal.rheology.export import read_fit_json

        prony = read_fit_json(prony)
    g_inf = float(prony["G_inf_Pa"])
    c = 2 * (1 + poisson_ratio)
    e_inf = c * g_inf
    e_t = float("nan")
    if np.isfinite(contact_time_s):
        g = g_inf + sum(float(m["G_Pa"]) * np.exp(-contact_time_s / float(m["tau_s"]))
                        for m in prony["modes"])
        e_t = c * g
    with np.errstate(divide="ignore", invalid="ignore"):
        return RheologyComparison(float(E_Pa), e_inf, float(E_Pa / e_inf - 1), contact_time_s,
                                  e_t, float(E_Pa / e_t - 1) if np.isfinite(e_t) else
                                  float("nan"))
