"""Write and read Prony fits: JSON result / material file, CSV mode table, Abaqus lines.

Material file schema (``afmconfocal.prony/1``)
----------------------------------------------
The JSON written by :func:`write_json` is both the fit report and the material
file read by ``fem`` (a scene says ``[material] prony = "fit.json"``); a
reader needs only the first block of keys. All values are SI.

=====================  =====================================================
key                    meaning
=====================  =====================================================
``schema``             ``"afmconfocal.prony/1"``
``modulus``            ``"G"`` (shear) or ``"E"`` (tensile data fitted as is)
``units``              ``{"modulus": "Pa", "time": "s", "frequency": "rad/s"}``
``G_inf_Pa``           long-term modulus G∞ (≥ 0; 0 for a liquid)
``G0_Pa``              instantaneous modulus G₀ = G∞ + ΣGᵢ
``n_modes``            N
``modes``              list of ``{"G_Pa", "tau_s", "g"}`` sorted by τ, with
                       ``g = G/G0`` (Abaqus relative modulus)
``sum_g``              Σgᵢ (Abaqus needs < 1)
=====================  =====================================================

Further keys: ``G0_95_Pa`` (delta-method interval), ``rms_rel_storage``,
``rms_rel_loss`` (or ``rms_rel_relaxation``), ``fit`` (weights, criterion,
RSS, AIC, BIC, residual and parameter counts, τ window, the N scan, residuals
per decade, time), ``warnings``, ``notes``, ``covariance`` (names and matrix of
the log-parameters), ``data`` (the fitted points, SI) and ``provenance``
(source file, its SHA-256, program version, UTC time).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from afmconfocal.rheology.diagnostics import G0_interval, residuals_by_decade
from afmconfocal.rheology.fit import PronyFit
from afmconfocal.rheology.prony import PronySeries
from afmconfocal.rheology.tables import FrequencySweep
from afmconfocal.util.atomic import write_text

__all__ = [
    "SCHEMA",
    "fit_to_dict",
    "write_json",
    "read_fit_json",
    "load_material",
    "write_modes_csv",
    "abaqus_lines",
    "write_abaqus",
]

SCHEMA = "afmconfocal.prony/1"


def _finite(v: float) -> float | int | None:
    if isinstance(v, int):
        return v
    return float(v) if math.isfinite(v) else None


def fit_to_dict(fit: PronyFit) -> dict[str, Any]:
    """The JSON-ready result object of a fit (see the module docstring)."""
    from afmconfocal import __version__

    s = fit.series
    lo, hi = G0_interval(s, fit.cov_log)
    out: dict[str, Any] = {
        "schema": SCHEMA,
        "modulus": fit.data.modulus,
        "units": {"modulus": "Pa", "time": "s", "frequency": "rad/s"},
        "G_inf_Pa": s.G_inf_Pa,
        "G0_Pa": s.G0_Pa,
        "n_modes": s.n_modes,
        "modes": [{"G_Pa": float(g), "tau_s": float(t), "g": float(r)}
                  for g, t, r in zip(s.G_Pa, s.tau_s, s.g_rel, strict=True)],
        "sum_g": float(s.g_rel.sum()),
        "G0_95_Pa": [lo, hi],
    }
    out["rms_rel_storage"] = out["rms_rel_loss"] = None  # stay null for G(t) data
    for k, v in fit.rms_rel.items():
        out[f"rms_rel_{k}"] = _finite(v)
    x = fit.data.omega_rad_s if isinstance(fit.data, FrequencySweep) else fit.data.t_s
    out["fit"] = {
        "domain": fit.domain, "weights": fit.weights, "criterion": fit.criterion,
        "rss": fit.rss, "aic": fit.aic, "bic": fit.bic, "n_residuals": fit.n_residuals,
        "n_parameters": fit.n_parameters, "tau_bounds_s": list(fit.tau_bounds_s),
        "scan": [{k: _finite(v) for k, v in r.items()} for r in fit.scan],
        "elapsed_s": fit.elapsed_s,
        "residuals_by_decade": {k: residuals_by_decade(x, r) for k, r in fit.residuals.items()},
    }
    out["warnings"] = list(fit.warnings)
    out["notes"] = list(fit.notes)
    out["covariance"] = {"names": list(fit.param_names), "matrix": fit.cov_log.tolist()}
    if isinstance(fit.data, FrequencySweep):
        out["data"] = {"omega_rad_s": x.tolist(), "G_storage_Pa": fit.data.G_storage_Pa.tolist(),
                       "G_loss_Pa": fit.data.G_loss_Pa.tolist()}
    else:
        out["data"] = {"t_s": x.tolist(), "G_Pa": fit.data.G_Pa.tolist()}
    src = Path(fit.data.source) if fit.data.source else None
    out["provenance"] = {
        "source": str(src) if src else None,
        "sha256": hashlib.sha256(src.read_bytes()).hexdigest() if src and src.is_file() else None,
        "n_points": fit.data.n,
        "dropped_rows": [i + 1 for i in fit.dropped_rows],
        "program": f"afmconfocal {__version__}",
        "method": "variable projection: NNLS moduli, bounded trust-region ln tau",
        "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    return out


def write_json(fit: PronyFit, path: str | Path) -> Path:
    """Write the result object / material file; returns the path."""
    path = Path(path)
    path.write_text(json.dumps(fit_to_dict(fit), indent=2) + "\n", encoding="utf-8")
    return path


def read_fit_json(path: str | Path) -> dict[str, Any]:
    """Read a fit JSON and check its schema and modes; raises ``ValueError`` naming the file."""
    path = Path(path)
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    if not isinstance(obj, dict) or "G_inf_Pa" not in obj or "modes" not in obj:
        raise ValueError(f"{path}: not a Prony fit (needs G_inf_Pa and modes)")
    try:
        for i, m in enumerate(obj["modes"]):
            if float(m["G_Pa"]) < 0 or float(m["tau_s"]) <= 0:
                raise ValueError(f"{path}: mode {i + 1} has G < 0 or tau <= 0")
    except (KeyError, TypeError):
        raise ValueError(f"{path}: each mode needs G_Pa and tau_s") from None
    if float(obj["G_inf_Pa"]) < 0:
        raise ValueError(f"{path}: G_inf_Pa < 0")
    return obj


def load_material(path: str | Path) -> PronySeries:
    """The :class:`PronySeries` of a material file (what ``fem`` reads)."""
    obj = read_fit_json(path)
    return PronySeries(
        G_inf_Pa=float(obj["G_inf_Pa"]),
        G_Pa=np.array([float(m["G_Pa"]) for m in obj["modes"]]),
        tau_s=np.array([float(m["tau_s"]) for m in obj["modes"]]),
    )


def write_modes_csv(series: PronySeries, path: str | Path) -> Path:
    """CSV table ``mode, tau_s, G_Pa, g`` (G∞ as mode ``inf`` with empty τ)."""
    fh = io.StringIO(newline="")
    w = csv.writer(fh)
    w.writerow(["mode", "tau_s", "G_Pa", "g"])
    g0 = series.G0_Pa
    w.writerow(["inf", "", f"{series.G_inf_Pa:.10g}",
                f"{series.G_inf_Pa / g0:.10g}" if g0 > 0 else ""])
    for i, (g, t, r) in enumerate(zip(series.G_Pa, series.tau_s, series.g_rel, strict=True)):
        w.writerow([i + 1, f"{t:.10g}", f"{g:.10g}", f"{r:.10g}"])
    return write_text(path, fh.getvalue(), newline="")


def abaqus_lines(series: PronySeries) -> list[str]:
    """``*VISCOELASTIC, TIME=PRONY`` block: lines ``g_i, k_i, tau_i`` (k_i = 0), with comments.

    The gᵢ are relative to the instantaneous modulus G₀; Abaqus requires
    Σgᵢ < 1 (a liquid, G∞ = 0, cannot be represented and gets a comment).
    """
    g0 = series.G0_Pa
    lines = [
        "** Prony series fitted by afmconfocal (shear relaxation, incompressible: k_i = 0)",
        f"** G0 = {g0:.8g} Pa (instantaneous), G_inf = {series.G_inf_Pa:.8g} Pa (long term)",
        f"** *HYPERELASTIC, NEO HOOKE: C10 = {g0 / 2:.8g} Pa with MODULI=INSTANTANEOUS, "
        f"or {series.G_inf_Pa / 2:.8g} Pa with MODULI=LONG TERM",
    ]
    sum_g = float(series.g_rel.sum())
    if not sum_g < 1:
        lines.append("** WARNING: sum g_i >= 1 (G_inf = 0): Abaqus requires sum g_i < 1")
    lines.append("*VISCOELASTIC, TIME=PRONY")
    for g, t in zip(series.g_rel, series.tau_s, strict=True):
        lines.append(f"{g:.8g}, 0., {t:.8g}")
    return lines


def write_abaqus(series: PronySeries, path: str | Path) -> Path:
    """Write :func:`abaqus_lines` to ``path`` (atomically)."""
    return write_text(path, "\n".join(abaqus_lines(series)) + "\n")
