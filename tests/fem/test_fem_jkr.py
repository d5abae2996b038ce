"""Analytic check of the cohesive law: the pull-off line force of a rigid cylinder
approaches JKR, -(3/4)(16 pi mu W^2 R)^(1/3), for a stiff, strong interface (issue 5).

R = 50 um, W = 1 mJ/m^2 (a_c/R = 0.12, near small strain), 4 surface elements per
cohesive-zone length; the sweep over the Maugis parameter and finer meshes is
``benchmarks/bench_jkr.py`` (docs/benchmarks.md)."""

import numpy as np
import pytest

from fem.apps.jkr import jkr_cylinder, jkr_pulloff_scene, maugis_parameter, run_pulloff

R, W, MU = 50e-6, 1e-3, 1.89e3


def test_fem_jkr_closed_forms():
    P_c, a_c = jkr_cylinder(R, W, MU)
    # P(a) = pi mu a^2 / R - sqrt(8 pi mu W a) has its minimum P_c at a_c
    a = np.linspace(0.2, 3, 20001) * a_c
    P = np.pi * MU * a**2 / R - np.sqrt(8 * np.pi * MU * W * a)
    assert a[np.argmin(P)] == pytest.approx(a_c, rel=1e-3)
    assert P.min() == pytest.approx(P_c, rel=1e-6)
    sc, info = jkr_pulloff_scene(R, W, 5.0)
    assert maugis_parameter(info["sigma_max"], R, W, MU) == pytest.approx(5.0)
    assert info["sigma_max"] * info["delta_f"] / 2 == pytest.approx(W)


def test_fem_jkr_pulloff_of_a_cylinder_within_5_percent():
    sc, info = jkr_pulloff_scene(R, W, 5.0, per_zone=4)
    res = run_pulloff(sc)
    hist = res["history"]
    assert np.all(np.isfinite(hist))
    ratio = res["P_min"] / info["P_jkr"]
    assert ratio == pytest.approx(1.0, abs=0.05), ratio
    # the minimum lies inside the retraction, not at its end: a real pull-off
    k = int(np.argmin(hist[:, 2]))
    assert k < len(hist) - 1 and hist[k, 1] > hist[0, 1] - 1e-6
