"""Cross-check against FElupe: the same frictionless indentation to 0.4R on the same mesh."""

import numpy as np
import pytest

from fem.problem.scene import Scene, build
from fem.solve.solver import run

fe = pytest.importorskip("felupe", reason="FElupe (extra 'test') is not installed")

R = 8.5e-6


def test_fem_normal_force_matches_felupe_over_the_approach():
    from fem.apps.crosscheck import felupe_indentation

    scene = Scene.from_dict({
        "geometry": {"radius": R, "substrate_width": 200e-6, "substrate_thickness": 50e-6},
        "material": {"shear_modulus": 1.89e3, "bulk_ratio": 5000},
        "loading": {"depth": 0.4 * R, "approach_speed": 1e-6, "hold": 0.0, "slide_speed": 1e-6,
                    "slide_distance": 0.0},
        "mesh": {"surface_element": 0.5e-6, "growth": 1.3},
        "solver": {"initial_increment": 0.17, "max_increment": 0.17, "rtol": 1e-8},
    })
    built = build(scene)
    depth, force = [], []

    def record(t, u, iterations):
        depth.append(R - built.path.position(t)[1])
        force.append(built.probe.line_force(u)[1])

    result = run(built.model, built.path, built.options, on_converged=record)
    assert result.success, result.message
    ref = felupe_indentation(built, np.array(depth), tol=1e-8)
    depth, force = np.array(depth), np.array(force)
    assert depth[-1] == pytest.approx(0.4 * R)
    assert len(depth) >= 10
    np.testing.assert_allclose(force, ref.normal_force, rtol=0.01)
    assert force[-1] > 0.01  # N/m: a real load, not a trivially small one
    assert np.all(np.diff(force) > 0)
