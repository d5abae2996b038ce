"""Hertz line contact: rigid cylinder on a deep incompressible substrate, small load.

Plane strain, E* = 4 mu: P = pi mu a^2 / R and p0 = 2 mu a / R (per unit length).
The contact half-width and the peak pressure are fitted to the computed nodal pressures
(p^2 linear in x^2 for the elliptical Hertz profile) and compared with the values the
computed load P implies.
"""

import numpy as np
import pytest

from fem.problem.scene import Scene, build
from fem.solve.solver import run

MU, R = 1.89e3, 8.5e-6


@pytest.fixture(scope="module")
def hertz_state():
    depth, h = 0.15e-6, 0.08e-6
    scene = Scene.from_dict({
        "geometry": {"radius": R, "substrate_width": 200e-6, "substrate_thickness": 50e-6},
        "material": {"shear_modulus": MU, "bulk_ratio": 5000},
        "loading": {"depth": depth, "approach_speed": 1e-6, "hold": 0.0, "slide_speed": 1e-6,
                    "slide_distance": 0.0},
        "mesh": {"surface_element": h, "fine_margin": 0.3e-6, "fine_depth": 1.5e-6,
                 "growth": 1.3},
        "solver": {"initial_increment": 0.075, "max_increment": 0.075, "rtol": 1e-8},
    })
    built = build(scene)
    result = run(built.model, built.path, built.options)
    assert result.success, result.message
    return built, result


def test_fem_hertz_half_width_and_peak_pressure(hertz_state):
    built, result = hertz_state
    probe = built.probe
    _, P = probe.line_force(result.u)
    a_hertz = np.sqrt(P * R / (np.pi * MU))
    p0_hertz = 2 * MU * a_hertz / R
    assert a_hertz / R < 0.1  # small load: a / R = 0.09
    x, p = probe.pressure(result.u)
    sel = p > 0.2 * p.max()
    slope, intercept = np.polyfit(x[sel] ** 2, p[sel] ** 2, 1)
    p0_fit, a_fit = np.sqrt(intercept), np.sqrt(-intercept / slope)
    assert a_fit == pytest.approx(a_hertz, rel=0.02)
    assert p0_fit == pytest.approx(p0_hertz, rel=0.02)
    assert p.max() == pytest.approx(p0_hertz, rel=0.02)
    # the contact edge (last node in contact) lies within one element of a
    edge = np.abs(x[p > 0]).max()
    assert abs(edge - a_hertz) < built.mesh.h_min
    # load recovered from the fitted half-width: P = pi mu a^2 / R
    assert np.pi * MU * a_fit**2 / R == pytest.approx(P, rel=0.03)


def test_fem_hertz_volume_preserved_and_symmetric(hertz_state):
    built, result = hertz_state
    fields = built.solid.fields(result.u)
    assert np.abs(fields["Jbar"] - 1).max() < 1e-3
    lateral, normal = built.probe.line_force(result.u)
    assert abs(lateral) < 1e-8 * normal
