"""Synthetic rheometer frequency sweep of 60:1 Sylgard 184 from the paper's Prony series.

Writes ``rheology_sylgard60.tsv``, a tab-separated export in the style of a
rotational rheometer (a preamble, a names row, a units row, columns angular
frequency / storage modulus / loss modulus / tan δ in rad/s and Pa), with 2 %
multiplicative Gaussian noise on G' and G'', and ``rheology_sylgard60.truth.json``
beside it: the generating series in the Prony material-file schema
(``afmconfocal.prony/1``, see :mod:`afmconfocal.rheology.export`) plus the noise
model and the noise floor (RMS relative residual of the truth against the noisy data).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from afmconfocal.rheology.prony import SYLGARD60

__all__ = ["generate", "NOISE_REL", "OMEGA_RAD_S"]

#: Relative (multiplicative) noise level of G' and G''.
NOISE_REL = 0.02
#: Angular frequencies of the sweep: 5 per decade, 0.01-100 rad/s.
OMEGA_RAD_S = np.logspace(-2, 2, 21)


def generate(out_dir: Path, seed: int) -> list[Path]:
    """Write the sweep and its truth into ``out_dir``; deterministic for ``seed``.

    Parameters
    ----------
    out_dir : Path
        Output folder (must exist).
    seed : int
        Seed of :func:`numpy.random.default_rng`.

    Returns
    -------
    list of Path
        The table and the truth JSON.
    """
    out_dir = Path(out_dir)
    rng = np.random.default_rng(seed)
    s = SYLGARD60
    w = OMEGA_RAD_S
    gp_true, gpp_true = s.storage(w), s.loss(w)
    gp = gp_true * (1 + NOISE_REL * rng.standard_normal(w.size))
    gpp = gpp_true * (1 + NOISE_REL * rng.standard_normal(w.size))
    table = out_dir / "rheology_sylgard60.tsv"
    lines = [
        "Synthetic rheometer export (afmconfocal synth rheology)",
        "Sample:\t60:1 Sylgard 184 (paper, Supplementary Note 2, Table 1)",
        "Geometry:\tparallel plate 25 mm, gap 1 mm",
        f"Test:\tfrequency sweep, strain 1 %, {NOISE_REL:.0%} multiplicative noise, seed {seed}",
        "",
        "Angular frequency\tStorage modulus\tLoss modulus\tTan(delta)",
        "rad/s\tPa\tPa\t-",
    ]
    for row in zip(w, gp, gpp, gpp / gp, strict=True):
        lines.append("\t".join(f"{v:.7g}" for v in row))
    table.write_text("\n".join(lines) + "\n", encoding="utf-8")
    floor_sto = float(np.sqrt(np.mean((gp_true / gp - 1) ** 2)))
    floor_loss = float(np.sqrt(np.mean((gpp_true / gpp - 1) ** 2)))
    truth = {
        "schema": "afmconfocal.prony/1",
        "modulus": "G",
        "units": {"modulus": "Pa", "time": "s", "frequency": "rad/s"},
        "G_inf_Pa": s.G_inf_Pa,
        "G0_Pa": s.G0_Pa,
        "n_modes": s.n_modes,
        "modes": [{"G_Pa": float(g), "tau_s": float(t), "g": float(r)}
                  for g, t, r in zip(s.G_Pa, s.tau_s, s.g_rel, strict=True)],
        "sum_g": float(s.g_rel.sum()),
        "noise": {"model": "multiplicative Gaussian on G' and G''", "rel_sd": NOISE_REL,
                  "seed": seed, "rng": "numpy.random.default_rng"},
        "noise_floor_rms_rel": {"storage": floor_sto, "loss": floor_loss},
        "data_file": table.name,
        "true_curves": {"omega_rad_s": w.tolist(), "G_storage_Pa": gp_true.tolist(),
                        "G_loss_Pa": gpp_true.tolist()},
    }
    truth_path = out_dir / "rheology_sylgard60.truth.json"
    truth_path.write_text(json.dumps(truth, indent=2) + "\n", encoding="utf-8")
    return [table, truth_path]
