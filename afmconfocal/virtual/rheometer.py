"""Virtual rheometer: a G′(ω), G″(ω) frequency sweep of the run's substrate.

The substrate's Prony series (the scene's ``[material] prony`` file; an elastic substrate
is G∞ = μ with no modes) gives G′ and G″ at 5 points per decade over 0.001–100 rad/s (low
enough to see the plateau below the slowest of the paper's modes, τ = 222 s), with
multiplicative Gaussian noise ``noise_rel`` on each, written as a rotational rheometer's
tab-separated export (a preamble, a names row, a units row; the format
:func:`afmconfocal.rheology.read_rheology` reads). An elastic substrate's loss modulus is
its loss floor ``tan_delta_floor`` × G′ (a rheometer never reads exactly zero).
"""

from __future__ import annotations

import numpy as np

from afmconfocal.rheology.prony import PronySeries
from afmconfocal.virtual.result import FemResult

__all__ = ["substrate_series", "sweep_table", "OMEGA_RAD_S"]

#: Angular frequencies of the sweep, rad/s.
OMEGA_RAD_S = np.logspace(-3, 2, 26)


def substrate_series(result: FemResult) -> PronySeries:
    """The substrate's Prony series (G∞ = μ and no modes when elastic)."""
    p = result.prony()
    if p is None:
        return PronySeries(G_inf_Pa=float(result.scene["material"]["shear_modulus"]))
    return PronySeries(G_inf_Pa=float(p["G_inf"]), G_Pa=np.asarray(p["G"], float),
                       tau_s=np.asarray(p["tau"], float))


def sweep_table(result: FemResult, rng: np.random.Generator, *, noise_rel: float = 0.01,
                tan_delta_floor: float = 1e-3, omega_rad_s: np.ndarray = OMEGA_RAD_S
                ) -> tuple[str, dict]:
    """The sweep as TSV text and its truth (the series, the noise)."""
    s = substrate_series(result)
    w = np.asarray(omega_rad_s, float)
    gp_true = s.storage(w)
    gpp_true = np.maximum(s.loss(w), tan_delta_floor * gp_true)
    gp = gp_true * (1 + noise_rel * rng.standard_normal(w.size))
    gpp = gpp_true * (1 + noise_rel * rng.standard_normal(w.size))
    lines = [
        "Virtual rheometer export (afmconfocal virtual)",
        f"Sample:\tsubstrate of fem result {result.name}",
        "Geometry:\tparallel plate 25 mm, gap 1 mm",
        f"Test:\tfrequency sweep, strain 1 %, {noise_rel:.0%} multiplicative noise",
        "",
        "Angular frequency\tStorage modulus\tLoss modulus\tTan(delta)",
        "rad/s\tPa\tPa\t-",
    ]
    lines += ["\t".join(f"{v:.7g}" for v in row)
              for row in zip(w, gp, gpp, gpp / gp, strict=True)]
    truth = {"kind": "virtual rheometer sweep", "result": result.name,
             "schema": "afmconfocal.prony/1", "modulus": "G", "G_inf_Pa": s.G_inf_Pa,
             "G0_Pa": s.G0_Pa, "modes": [{"G_Pa": float(g), "tau_s": float(t)}
                                         for g, t in zip(s.G_Pa, s.tau_s, strict=True)],
             "noise_rel": noise_rel, "tan_delta_floor": tan_delta_floor}
    return "\n".join(lines) + "\n", truth
