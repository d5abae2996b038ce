"""Fold / no-fold outcomes on a coarse mesh (h = 0.5 um, 80 x 30 um substrate, elastic
1.89 kPa, depth 0.4R, delta_f = 2 um, K = 2e11 N/m^3): the interfacial strength decides.

The full paper cases (200 x 50 um, h down to 0.2 um, long slides) are benchmarks
(``benchmarks/bench_fem_physics.py``, results in ``docs/benchmarks.md``).
"""

import numpy as np
import pytest

from fem.output import Recorder, summary
from fem.scene import Scene, build, make_path
from fem.solver import run

R = 8.5e-6


def coarse(sigma, slide, run_to):
    d = {
        "geometry": {"radius": R, "substrate_width": 80e-6, "substrate_thickness": 30e-6},
        "material": {"shear_modulus": 1.89e3, "bulk_ratio": 2000},
        "loading": {"depth": 0.4 * R, "approach_speed": 1e-6, "hold": 17.0,
                    "slide_speed": 1e-6, "slide_distance": slide},
        "mesh": {"surface_element": 0.5e-6, "growth": 1.25, "max_element": 3e-6,
                 "fine_margin": 3e-6, "fine_depth": 5e-6},
        "interface": {"sigma_max": sigma, "delta_f": 2e-6, "stiffness": 2e11,
                      "tangent": "implex"},
        "damping": {"factor": 0.01},
        "solver": {"initial_increment": 0.2, "max_increment": 0.05, "rtol": 1e-4,
                   "min_increment": 1e-9, "max_iterations": 20},
    }
    sc = Scene.from_dict(d)
    b = build(sc)  # mesh of the long slide, path cut short
    sc.loading["slide_distance"] = run_to
    b.path = make_path(sc)
    b.probe.path = b.path
    b.folds.position = b.path.position
    rec = Recorder(b)
    res = run(b.model, b.path, b.options, on_converged=rec)
    assert res.success, res.message
    assert np.all(np.isfinite(res.u)) and b.solid.fields(res.u)["J_min"].min() > 0
    return b, summary(b, res, rec), rec.history()


def test_fem_folds_strong_interface_folds_at_the_leading_edge():
    b, s, h = coarse(8e3, 16e-6, 11e-6)
    assert s["fold_detected"]
    nuc = next(e for e in s["fold_events"] if e["event"] == "nucleation")
    assert nuc["fold_x_m"] > nuc["x_m"] + 0.5 * R  # ahead of the probe: the leading edge
    assert s["fold_size_max_m"] >= s["fold_threshold_m"]
    assert h[-1, 7] == pytest.approx(max(h[:, 7]), rel=0.5)  # history column fold_size_m


def test_fem_folds_weak_interface_slips_without_folding():
    b, s, h = coarse(2.5e3, 16e-6, 4.5e-6)
    assert not s["fold_detected"]
    assert s["fold_size_raw_max_m"] < s["fold_threshold_m"]
