"""An effect that is off gives the result of that effect with a zero parameter (1e-8)."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from afmconfocal.simulate import Effects, make_scene, simulate

BASE = {"d_over_R": 0.3, "v": 1e-6, "slide_distance": 1.5e-6, "hold": 2.0, "level": "fast"}


def _run(effects, store):
    scene = make_scene(effects=effects, **BASE)
    scene["solver"]["rtol"] = 1e-11  # compare the physics, not the Newton tolerance
    h, summary = simulate(scene, store)
    assert summary["success"], summary["message"]
    last = pd.read_csv(store / h / "history.csv").iloc[-1]
    return summary, last


def _same(a, b, rel=1e-8):
    (sa, la), (sb, lb) = a, b
    for key in ("F_normal_end_of_hold_N", "F_peak_N", "x_peak_m"):
        assert sa[key] == pytest.approx(sb[key], rel=rel), key
    for col in ("x_m", "F_normal_N", "F_lateral_N"):
        assert la[col] == pytest.approx(lb[col], rel=rel, abs=1e-14), col


@pytest.fixture(scope="module")
def elastic(tmp_path_factory):
    store = tmp_path_factory.mktemp("store")
    return store, _run(Effects(self_contact="off"), store)


def test_prony_with_zero_moduli_is_elastic(elastic, tmp_path):
    store, ref = elastic
    fit = tmp_path / "zero.json"
    fit.write_text(json.dumps({"schema": "afmconfocal.prony/1", "modulus": "G",
                               "G_inf_Pa": 1890.0, "n_modes": 2,
                               "modes": [{"G_Pa": 0.0, "tau_s": 0.1, "g": 0.0},
                                         {"G_Pa": 0.0, "tau_s": 10.0, "g": 0.0}]}))
    _same(_run(Effects(prony=str(fit), self_contact="off"), store), ref)


def test_vanishing_interface_is_no_adhesion(elastic):
    store, ref = elastic
    _same(_run(Effects(sigma_max=1e-9, self_contact="off"), store), ref)
