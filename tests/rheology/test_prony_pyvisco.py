"""Cross-check against pyvisco 2.1.3 on the same data in the same run (skipped without it)."""

from __future__ import annotations

import io
import sys
import warnings

import numpy as np
import pytest

from afmconfocal.rheology import PronySeries, read_rheology


def pyvisco_series(tmp_path, w, gp_kpa, gpp_kpa, optimise: bool) -> PronySeries:
    load = pytest.importorskip("pyvisco.load", reason="pyvisco not installed (bench extra)")
    from pyvisco import master, prony

    p = tmp_path / "pyvisco.csv"
    rows = [f"{a:.17g},{b:.17g},{c:.17g}" for a, b, c in zip(w / (2 * np.pi), gp_kpa, gpp_kpa,
                                                           strict=True)]
    p.write_text("f,G_stor,G_loss\nHz,kPa,kPa\n" + "\n".join(rows) + "\n")
    with warnings.catch_warnings():  # pyvisco's own pandas deprecation warnings
        warnings.simplefilter("ignore")
        stdout, sys.stdout = sys.stdout, io.StringIO()
        try:
            df, _ = load.user_master(load.file(str(p)), "freq", RefT=23, modul="G")
            df = master.smooth(df, win=1)
            res, _ = prony.fit(prony.discretize(df, window="round", nprony=0), df, opt=optimise)
        finally:
            sys.stdout = stdout
    terms = res["df_terms"]
    g0 = float(terms["G_0"].iloc[0]) * 1e3
    alpha = terms["alpha_i"].to_numpy(float)
    keep = alpha > 0
    return PronySeries(g0 * (1 - alpha.sum()), alpha[keep] * g0,
                       terms["tau_i"].to_numpy(float)[keep])


@pytest.mark.parametrize("optimise", [False, True])
def test_loss_error_at_least_3x_smaller_than_pyvisco(sylgard_csv, sylgard_fit, tmp_path,
                                                     optimise):
    d = read_rheology(sylgard_csv)
    s = pyvisco_series(tmp_path, d.omega_rad_s, d.G_storage_Pa / 1e3, d.G_loss_Pa / 1e3,
                       optimise)
    pv_loss = np.sqrt(np.mean((s.loss(d.omega_rad_s) / d.G_loss_Pa - 1) ** 2))
    assert pv_loss > 0.2  # pyvisco misses G'' (reference: 38 % optimised, 150+ % default)
    assert pv_loss >= 3 * sylgard_fit.rms_rel["loss"]
