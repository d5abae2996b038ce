"""Benchmark: afmconfocal Prony fit against pyvisco and plain NNLS, same data, same run.

Usage::

    python benchmarks/bench_prony.py [--repeat 3] [--json results.json]

Data: ``../shared/data/rheology/synthetic_sylgard60.csv`` (the paper's 6-mode
series, 2 % noise; noisy and noise-free columns) and pyvisco's 26-decade master
curve, both read relative to the repository root. Errors are RMS relative
residuals against the noisy data and against the noise-free curves, G∞, G₀,
and the RMS / max relative error of G(t) on 0.01-100 s against the generating
series. Times are the median of ``--repeat`` runs (wall clock, one process).
Without pyvisco installed its rows say "pyvisco not installed".
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import nnls

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _common import machine_line  # noqa: E402

from afmconfocal.rheology import SYLGARD60, PronySeries, fit_prony, read_rheology  # noqa: E402
from afmconfocal.rheology._threads import single_blas_thread  # noqa: E402
from afmconfocal.rheology.prony import design_matrix  # noqa: E402

DATA = Path(os.environ.get("AFMCONFOCAL_SHARED", ROOT.parent / "shared")) / "data" / "rheology"
T_EVAL = np.logspace(-2, 2, 81)


def timed(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))


def nnls_grid(w, gp, gpp, per_decade, lo, hi):
    """Plain NNLS on a fixed log τ grid, relative residuals, G∞ free."""
    n = max(int(round(np.log10(hi / lo) * per_decade)) + 1, 2)
    tau = np.logspace(np.log10(lo), np.log10(hi), n)
    a = design_matrix(tau, omega_rad_s=w)
    y = np.concatenate([gp, gpp])
    c, _ = nnls(a / y[:, None], np.ones_like(y), maxiter=50 * a.shape[1])
    keep = c[1:] > 0
    return PronySeries(c[0], c[1:][keep], tau[keep])


def lstsq_grid(w, gp, gpp, per_decade, lo, hi):
    """Unconstrained least squares on the same grid (the sign-alternation failure)."""
    n = max(int(round(np.log10(hi / lo) * per_decade)) + 1, 2)
    tau = np.logspace(np.log10(lo), np.log10(hi), n)
    a = design_matrix(tau, omega_rad_s=w)
    y = np.concatenate([gp, gpp])
    c = np.linalg.lstsq(a / y[:, None], np.ones_like(y), rcond=None)[0]
    return c, tau


def pyvisco_fit(w, gp_kpa, gpp_kpa, mode, modul="G", unit="kPa"):
    """pyvisco 2.1.3 headless path; returns a PronySeries in Pa (or None)."""
    from pyvisco import load, master, opt, prony

    f = w / (2 * np.pi)
    text = f"f,{modul}_stor,{modul}_loss\nHz,{unit},{unit}\n" + "\n".join(
        f"{a:.17g},{b:.17g},{c:.17g}" for a, b, c in zip(f, gp_kpa, gpp_kpa, strict=True))
    with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as fh:
        fh.write(text + "\n")
    data = load.file(fh.name)
    df, _ = load.user_master(data, "freq", RefT=23, modul=modul)
    df = master.smooth(df, win=1)
    with warnings.catch_warnings(), io.StringIO() as sink:
        warnings.simplefilter("ignore")
        stdout, sys.stdout = sys.stdout, sink
        try:
            dis = prony.discretize(df, window="round", nprony=0)
            res, _ = prony.fit(dis, df, opt=(mode != "default"))
            if mode == "nprony":
                by_n, n_opt, _ = opt.nprony(df, res, window="min", opt=1.5)
                res = by_n[n_opt]
        finally:
            sys.stdout = stdout
    terms = res["df_terms"]
    scale = {"kPa": 1e3, "MPa": 1e6, "Pa": 1.0}[unit]
    g0 = float(terms[f"{modul}_0"].iloc[0]) * scale
    alpha = terms["alpha_i"].to_numpy(float)
    gi = alpha * g0
    keep = gi > 0
    return PronySeries(g0 * (1 - alpha.sum()), gi[keep], terms["tau_i"].to_numpy(float)[keep])


def metrics(s, w, gp, gpp, gp_true=None, gpp_true=None):
    r = lambda m, d: float(np.sqrt(np.mean((m / d - 1) ** 2)))  # noqa: E731
    out = {"N": s.n_modes, "Gp": r(s.storage(w), gp), "Gpp": r(s.loss(w), gpp),
           "G_inf_kPa": s.G_inf_Pa / 1e3, "G0_kPa": s.G0_Pa / 1e3,
           "min_G_kPa": float(min(s.G_Pa.min(initial=np.inf), s.G_inf_Pa)) / 1e3}
    if gp_true is not None:
        out["Gp_true"], out["Gpp_true"] = r(s.storage(w), gp_true), r(s.loss(w), gpp_true)
        e = s.relaxation(T_EVAL) / SYLGARD60.relaxation(T_EVAL) - 1
        out["Gt_rms"], out["Gt_max"] = float(np.sqrt(np.mean(e**2))), float(np.abs(e).max())
    return out


def pct(v):
    return "" if v is None else f"{100 * v:.2f} %"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    src = DATA / "synthetic_sylgard60.csv"
    if not src.is_file():
        print(f"shared data not found: {src}", file=sys.stderr)
        return 2
    try:
        import pyvisco

        pv_version = pyvisco.__version__ if hasattr(pyvisco, "__version__") else "installed"
    except ImportError:
        pv_version = None
    raw = pd.read_csv(src)
    w = raw["omega_rad_s"].to_numpy()
    gp, gpp = raw["Gp_kPa"].to_numpy() * 1e3, raw["Gpp_kPa"].to_numpy() * 1e3
    gpt, gppt = raw["Gp_true_kPa"].to_numpy() * 1e3, raw["Gpp_true_kPa"].to_numpy() * 1e3
    data = read_rheology(src)
    rows = []

    def add(name, fn):
        try:
            s, t = timed(fn, args.repeat)
        except ImportError:
            rows.append({"method": name, "note": "pyvisco not installed"})
            return
        rows.append({"method": name, **metrics(s, w, gp, gpp, gpt, gppt), "time_s": t})

    print(machine_line("bench_prony", f"pyvisco {pv_version or 'not installed'}") + "\n")
    add("afmconfocal (VarPro, BIC)", lambda: fit_prony(data).series)
    add("pyvisco default (round, GUSTL NNLS)",
        lambda: pyvisco_fit(w, gp / 1e3, gpp / 1e3, "default"))
    add("pyvisco opt=True (L-BFGS-B)", lambda: pyvisco_fit(w, gp / 1e3, gpp / 1e3, "opt"))
    add("pyvisco opt.nprony", lambda: pyvisco_fit(w, gp / 1e3, gpp / 1e3, "nprony"))
    lo, hi = 0.1 / w.max(), 10 / w.min()
    with single_blas_thread():
        add("plain NNLS, 4/decade, [0.1/ω_max, 10/ω_min]",
            lambda: nnls_grid(w, gp, gpp, 4, lo, hi))
    print("## Synthetic 60:1 Sylgard (2 % noise; floor 1.66 % / 1.93 %)\n")
    print("| method | N | G' noisy | G'' noisy | G' true | G'' true | G∞ (kPa) | G₀ (kPa) "
          "| G(t) RMS | G(t) max | time |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "note" in r:
            print(f"| {r['method']} | {r['note']} | | | | | | | | | |")
            continue
        print(f"| {r['method']} | {r['N']} | {pct(r['Gp'])} | {pct(r['Gpp'])} | "
              f"{pct(r['Gp_true'])} | {pct(r['Gpp_true'])} | {r['G_inf_kPa']:.3f} | "
              f"{r['G0_kPa']:.2f} | {pct(r['Gt_rms'])} | {pct(r['Gt_max'])} | "
              f"{1e3 * r['time_s']:.1f} ms |")
    ours = rows[0]
    pv = [r for r in rows if r["method"].startswith("pyvisco") and "note" not in r]
    if pv:
        best = min(pv, key=lambda r: r["Gpp"])
        print(f"\nG'' error ratio, best pyvisco ({best['method']}) / afmconfocal: "
              f"{best['Gpp'] / ours['Gpp']:.1f}× (noisy), "
              f"{best['Gpp_true'] / ours['Gpp_true']:.1f}× (true); "
              f"time ratio {ours['time_s'] / best['time_s']:.1f}×")
    # accuracy against cost
    print("\n## Accuracy against cost (same data)\n")
    print("| method | setting | N (non-zero) | G' noisy | G'' noisy | G(t) RMS | G(t) max "
          "| min modulus (kPa) | time |")
    print("|---|---|---|---|---|---|---|---|---|")
    cost = []
    for n in range(3, 10):
        s, t = timed(lambda n=n: fit_prony(data, modes=n).series, args.repeat)
        m = metrics(s, w, gp, gpp, gpt, gppt)
        cost.append({"method": "afmconfocal", "setting": f"N = {n}", **m, "time_s": t})
    for per in (1, 2, 4, 8, 16):
        with single_blas_thread():
            s, t = timed(lambda per=per: nnls_grid(w, gp, gpp, per, lo, hi), args.repeat)
        m = metrics(s, w, gp, gpp, gpt, gppt)
        cost.append({"method": "plain NNLS", "setting": f"{per}/decade", **m, "time_s": t})
    for per in (1, 2, 4, 8):
        c, tau = lstsq_grid(w, gp, gpp, per, lo, hi)
        cost.append({"method": "unconstrained lstsq", "setting": f"{per}/decade",
                     "N": int(tau.size), "min_G_kPa": float(c.min()) / 1e3,
                     "negative": int((c < 0).sum())})
    for r in cost:
        if "Gp" not in r:
            print(f"| {r['method']} | {r['setting']} | {r['N']} ({r['negative']} negative) | | | "
                  f"| | {r['min_G_kPa']:.3g} | |")
            continue
        print(f"| {r['method']} | {r['setting']} | {r['N']} | {pct(r['Gp'])} | {pct(r['Gpp'])} | "
              f"{pct(r['Gt_rms'])} | {pct(r['Gt_max'])} | {r['min_G_kPa']:.3g} | "
              f"{1e3 * r['time_s']:.1f} ms |")
    # 26-decade master curve
    mc_path = DATA / "pyvisco_freq_user_master.csv"
    mc_rows = []
    if mc_path.is_file():
        mc = read_rheology(mc_path)
        wm, ep, epp = mc.omega_rad_s, mc.G_storage_Pa, mc.G_loss_Pa
        s, t = timed(lambda: fit_prony(mc).series, 1)
        mc_rows.append({"method": "afmconfocal (VarPro, BIC)", **metrics(s, wm, ep, epp),
                        "time_s": t})
        for mode in ("default", "opt"):
            try:
                s, t = timed(lambda mode=mode: pyvisco_fit(wm, ep / 1e6, epp / 1e6, mode, "E",
                                                           "MPa"), 1)
                mc_rows.append({"method": f"pyvisco {mode}", **metrics(s, wm, ep, epp),
                                "time_s": t})
            except ImportError:
                mc_rows.append({"method": f"pyvisco {mode}", "note": "pyvisco not installed"})
        with single_blas_thread():
            s, t = timed(lambda: nnls_grid(wm, ep, epp, 2, 0.02 / wm.max(), 50 / wm.min()), 1)
        mc_rows.append({"method": "plain NNLS, 2/decade", **metrics(s, wm, ep, epp),
                        "time_s": t})
        print("\n## pyvisco 26-decade master curve (E', E''; Kramers-Kronig-inconsistent end)\n")
        print("| method | N | E' | E'' | E∞ (MPa) | E₀ (MPa) | min modulus | time |")
        print("|---|---|---|---|---|---|---|---|")
        for r in mc_rows:
            if "note" in r:
                print(f"| {r['method']} | {r['note']} | | | | | | |")
                continue
            print(f"| {r['method']} | {r['N']} | {pct(r['Gp'])} | {pct(r['Gpp'])} | "
                  f"{r['G_inf_kPa'] / 1e3:.4g} | {r['G0_kPa'] / 1e3:.5g} | "
                  f"{r['min_G_kPa'] * 1e3:.3g} Pa | {1e3 * r['time_s']:.0f} ms |")
    if args.json:
        args.json.write_text(json.dumps({"sylgard": rows, "cost": cost, "master": mc_rows},
                                        indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
