"""Hard cases stay stable: deep indentation, very coarse mesh, a too-large first
increment, bulk/shear ratio 1e4, and a clean stop (no NaN) when a run cannot go on."""

import numpy as np
import pytest

from fem.post.output import Recorder, write_outputs
from fem.problem.scene import Scene, build
from fem.solve.solver import run

R, MU = 8.5e-6, 1.89e3


def scene(depth, h, slide=0.0, bulk_ratio=5000, **solver):
    return Scene.from_dict({
        "geometry": {"radius": R, "substrate_width": 200e-6, "substrate_thickness": 50e-6},
        "material": {"shear_modulus": MU, "bulk_ratio": bulk_ratio},
        "loading": {"depth": depth, "approach_speed": 1e-6, "hold": 17.0, "slide_speed": 1e-6,
                    "slide_distance": slide},
        "mesh": {"surface_element": h, "growth": 1.3, "fine_margin": 2e-6},
        "solver": {"initial_increment": 0.2, "max_increment": 0.4, **solver},
    })


def final_state(built, result):
    assert result.success, result.message
    assert np.all(np.isfinite(result.u))
    f = built.solid.fields(result.u)
    assert np.all(f["J_min"] > 0)
    return f


def test_fem_deep_indentation_to_0p9R():
    built = build(scene(0.9 * R, 1.0e-6))
    normal = []
    result = run(built.model, built.path, built.options,
                 on_converged=lambda t, u, it: normal.append(built.probe.line_force(u)[1]))
    f = final_state(built, result)
    assert np.abs(f["Jbar"] - 1).max() < 1e-3
    assert np.all(np.diff(normal[:-1]) > 0) and normal[-1] > 0.04  # N/m
    # elastic sink-in: the contact edge stays inside the chord of the undeformed surface
    x, p = built.probe.pressure(result.u)
    edge = np.abs(x[p > 0]).max()
    assert 0.6 * R < edge < np.sqrt(0.9 * R * (2 * R - 0.9 * R))
    # penalty penetration stays a small fraction of the element size
    assert -built.probe.gaps(result.u)[0].min() < 0.05 * built.mesh.h_min


def test_fem_very_coarse_mesh_indent_and_slide():
    built = build(scene(0.4 * R, 4e-6, slide=4e-6, initial_increment=0.5, max_increment=1.0))
    assert built.mesh.n_cells < 1000
    result = run(built.model, built.path, built.options)
    final_state(built, result)
    lateral, normal = built.probe.line_force(result.u)
    assert normal > 0
    assert abs(lateral) < 0.1 * normal  # frictionless: small lateral force


def test_fem_first_increment_too_large_is_cut_back():
    built = build(scene(0.4 * R, 1.0e-6, initial_increment=3.4, max_increment=3.4,
                       max_iterations=6))
    result = run(built.model, built.path, built.options)
    final_state(built, result)
    assert result.cutbacks >= 1
    ref = build(scene(0.4 * R, 1.0e-6))
    ref_result = run(ref.model, ref.path, ref.options)
    assert built.probe.line_force(result.u)[1] == pytest.approx(
        ref.probe.line_force(ref_result.u)[1], rel=1e-6)


def test_fem_bulk_ratio_1e4():
    built = build(scene(0.4 * R, 1.0e-6, bulk_ratio=1e4))
    result = run(built.model, built.path, built.options)
    f = final_state(built, result)
    assert np.abs(f["Jbar"] - 1).max() < 5e-4
    ref = build(scene(0.4 * R, 1.0e-6, bulk_ratio=1e3))
    ref_result = run(ref.model, ref.path, ref.options)
    # nearly incompressible limit: kappa/mu from 1e3 to 1e4 changes the force by < 1 %
    assert built.probe.line_force(result.u)[1] == pytest.approx(
        ref.probe.line_force(ref_result.u)[1], rel=0.01)


def test_fem_stops_cleanly_with_last_converged_state(tmp_path):
    built = build(scene(0.4 * R, 1.0e-6, initial_increment=0.5, max_increment=0.5,
                       min_increment=0.3, max_iterations=1))
    rec = Recorder(built)
    result = run(built.model, built.path, built.options, on_converged=rec)
    assert not result.success
    assert "stopped at t" in result.message and "minimum" in result.message
    assert np.all(np.isfinite(result.u))
    summary = write_outputs(tmp_path, built, result, rec)
    assert summary["success"] is False
    assert summary["final_time_s"] == pytest.approx(result.time)
    assert (tmp_path / "result.h5").exists()
