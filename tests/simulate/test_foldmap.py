"""Fold-map bisection (the solver replaced by a known boundary, so the logic is exact)."""

from __future__ import annotations

import numpy as np
import pytest

from afmconfocal.simulate import engine as engine_module
from afmconfocal.simulate import foldmap
from afmconfocal.simulate.store import scene_hash


@pytest.fixture
def fake_fem(monkeypatch):
    """A stand-in for fem: folds when sigma_max > 4 kPa + 100 kPa·m²/J · W (a sloped line)."""
    calls = []

    def fake_run(scenes, root, **kw):
        rep = engine_module.SweepReport()
        for sc in scenes:
            s, w = sc["interface"]["sigma_max"], sc["meta"]["W_ad_J_m2"]
            h = scene_hash(sc)
            calls.append(h)
            rep.hashes.append(h)
            rep.summaries[h] = {"fold_detected": bool(s > 4e3 + 1e5 * w), "F_peak_N": s * 1e-12}
        return rep

    monkeypatch.setattr(foldmap, "run_scenes", fake_run)
    return calls


def test_bisection_finds_the_boundary(fake_fem, tmp_path):
    W = [2e-3, 20e-3, 0.1]  # the last one never folds below 12 kPa
    df = foldmap.fold_map(W, tmp_path, sigma_lo=1e3, sigma_hi=12e3, steps=8)
    for w in W:
        true = 4e3 + 1e5 * w
        b = df.loc[df.W_ad_J_m2 == w, "boundary_sigma_Pa"].iloc[0]
        if true < 12e3:
            assert b == pytest.approx(true, abs=(12e3 - 1e3) / 2**8)
        else:
            assert np.isnan(b)  # never folds within the bracket: reported, not guessed
    # two bracket runs per W, then one per step and W still bracketed
    assert len(fake_fem) == 2 * 3 + 8 * 2
    assert set(df.columns) >= {"W_ad_J_m2", "sigma_max_Pa", "delta_f_m", "fold_detected",
                               "boundary_sigma_Pa"}
    np.testing.assert_allclose(df.delta_f_m, 2 * df.W_ad_J_m2 / df.sigma_max_Pa)
