"""Physics items in scenes: zero-parameter limits, items only when enabled, stiff layer,
summary fields, and the hard cases (no NaN, no inverted element, no silent failure)."""

import json

import numpy as np
import pytest

from fem.post.output import Recorder, line_forces, summary, write_outputs
from fem.problem.scene import Scene, build
from fem.solve.solver import run

R, MU = 8.5e-6, 1.89e3


def scene(h=1.0e-6, slide=1.0e-6, **tables):
    d = {
        "geometry": {"radius": R, "substrate_width": 80e-6, "substrate_thickness": 30e-6},
        "material": {"shear_modulus": MU, "bulk_ratio": 2000},
        "loading": {"depth": 0.4 * R, "approach_speed": 1e-6, "hold": 17.0,
                    "slide_speed": 1e-6, "slide_distance": slide},
        "mesh": {"surface_element": h, "growth": 1.25, "max_element": 3e-6,
                 "fine_margin": 3e-6, "fine_depth": 5e-6},
        "solver": {"initial_increment": 0.2, "max_increment": 0.1, "rtol": 1e-4,
                   "min_increment": 1e-9, "max_iterations": 20},
    }
    for k, v in tables.items():
        d.setdefault(k, {}).update(v)
    return Scene.from_dict(d)


def go(sc):
    b = build(sc)
    rec = Recorder(b)
    res = run(b.model, b.path, b.options, on_converged=rec)
    return b, res, rec


def sound(b, res):
    assert np.all(np.isfinite(res.u))
    assert b.solid.fields(res.u)["J_min"].min() > 0  # per Gauss point
    return res


INTERFACE = {"sigma_max": 5.5e3, "delta_f": 2e-6, "tangent": "secant"}


def test_fem_physics_items_only_when_enabled(tmp_path):
    assert sorted(build(scene()).extras) == []
    b = build(scene(interface=INTERFACE, damping={"factor": 0.01},
                    layer={"thickness": 1e-6, "modulus_ratio": 1.0}))
    assert sorted(b.extras) == ["cohesive", "damping", "selfcontact"]  # ratio 1: no layer
    assert b.folds is not None
    b = build(scene(interface=INTERFACE, selfcontact={"enabled": False}))
    assert sorted(b.extras) == ["cohesive"] and b.folds is None


def test_fem_physics_zero_strength_equals_no_adhesion():
    # tight Newton tolerance: the implex law cuts increments where a bond fails at once,
    # so the two runs take different increments and agree only to their tolerance
    tight = {"rtol": 1e-10}
    _, ref, _ = go(scene(slide=0.0, solver=tight))
    b, res, _ = go(scene(slide=0.0, interface={"sigma_max": 1e-9, "delta_f": 2e-6},
                         selfcontact={"enabled": False}, solver=tight))
    assert res.success
    assert np.abs(res.u - ref.u).max() <= 1e-8 * np.abs(ref.u).max()


def test_fem_physics_prony_with_zero_moduli_equals_elastic(tmp_path):
    f = tmp_path / "zero.json"
    f.write_text(json.dumps({"schema": "afmconfocal.prony/1", "modulus": "G",
                             "G_inf_Pa": MU, "G0_Pa": MU, "n_modes": 2,
                             "modes": [{"G_Pa": 0.0, "tau_s": 0.1, "g": 0.0},
                                       {"G_Pa": 0.0, "tau_s": 10.0, "g": 0.0}]}))
    _, ref, _ = go(scene())
    b, res, _ = go(scene(material={"prony": str(f)}))
    assert "viscoelastic" in b.extras and res.success
    assert np.abs(res.u - ref.u).max() <= 1e-8 * np.abs(ref.u).max()


def test_fem_physics_prony_relaxes_during_the_hold(tmp_path):
    f = tmp_path / "fit.json"
    f.write_text(json.dumps({"schema": "afmconfocal.prony/1", "modulus": "G",
                             "G_inf_Pa": MU, "G0_Pa": 3 * MU, "n_modes": 1,
                             "modes": [{"G_Pa": 2 * MU, "tau_s": 2.0, "g": 2 / 3}]}))
    b, res, rec = go(scene(slide=0.0, material={"prony": str(f)}))
    sound(b, res)
    h = rec.history()
    end_app = np.flatnonzero(np.isclose(h[:, 0], 3.4))[0]
    # the normal force relaxes towards the elastic (G_inf) value during the 17 s hold
    _, ref, ref_rec = go(scene(slide=0.0))
    f_el = ref_rec.history()[-1, 3]
    assert h[end_app, 3] > 1.3 * f_el
    assert h[-1, 3] == pytest.approx(f_el, rel=0.02)


def test_fem_physics_stiff_layer_stiffens():
    _, ref, rr = go(scene(slide=0.0))
    b, res, rec = go(scene(slide=0.0, layer={"thickness": 1e-6, "modulus_ratio": 100.0}))
    sound(b, res)
    assert rec.history()[-1, 3] > 1.2 * rr.history()[-1, 3]


def test_fem_physics_summary_fields_and_atomic_outputs(tmp_path):
    b, res, rec = go(scene(interface=INTERFACE, damping={"factor": 0.01}))
    s = write_outputs(tmp_path, b, res, rec)
    for key in ("fold_detected", "fold_size_max_m", "fold_nucleation_x_m", "fold_release_x_m",
                "F_peak_N", "damping_energy_fraction", "fold_events", "fold_size_at_peak_m",
                "fold_before_peak", "damping_scale_max"):
        assert key in s
    assert 0 <= s["damping_energy_fraction"] < 0.05
    assert json.loads((tmp_path / "summary.json").read_text())["W_ad_J_m2"] == \
        pytest.approx(5.5e-3)
    header = (tmp_path / "history.csv").read_text().splitlines()[0].split(",")
    assert "fold_size_m" in header
    assert not list(tmp_path.glob(".*.tmp"))
    # adhesion: the interface holds the probe laterally (far above the frictionless value)
    fl, fn = line_forces(b, res.u)
    assert fl > 0.1 * fn


@pytest.mark.parametrize("interface", [
    {"sigma_max": 20e3, "delta_f": 2e-6},     # very strong interface
    {"sigma_max": 3e3, "delta_f": 0.33e-6},  # short final separation (W_ad 0.5 mJ/m^2)
])
def test_fem_physics_hard_interfaces_stay_sound(interface):
    b, res, rec = go(scene(slide=2e-6, interface={**interface, "tangent": "secant"},
                           damping={"factor": 0.01}))
    sound(b, res)
    assert res.success, res.message
    s = summary(b, res, rec)
    assert np.isfinite(s["F_peak_N"]) and s["F_peak_N"] > 0


def test_fem_physics_stop_after_the_peak():
    """``[loading] stop = "peak"`` ends the slide once F_L fell 25 % below its maximum."""
    sc = scene(slide=10e-6, interface={"sigma_max": 2.5e3, "delta_f": 2e-6,
                                       "tangent": "implex"},
               selfcontact={"enabled": False}, damping={"factor": 0.05},
               loading={"stop": "peak"})
    b, res, rec = go(sc)
    assert res.success and "below its peak" in res.message, res.message
    h = rec.history()
    slide = h[:, 1] > 0
    fl = h[slide, 4]
    assert fl[-1] < 0.75 * fl.max() and fl[-2] >= 0.75 * fl.max()  # stopped at once
    assert h[-1, 1] < 10e-6
    s = summary(b, res, rec)
    assert s["F_peak_N"] == pytest.approx(fl.max())


def test_fem_physics_retract_phase_and_bad_stop():
    sc = scene(slide=2e-6, loading={"retract_distance": 5e-6, "retract_speed": 2e-6})
    p = build(sc).path
    ret = p.phases[-1]
    assert ret.name == "retract" and ret.t1 - ret.t0 == pytest.approx(2.5)
    assert p.position(ret.t1) == pytest.approx([2e-6, R - 0.4 * R + 5e-6])
    with pytest.raises(ValueError, match=r"\[loading\] stop: must be one of"):
        sc.updated({"loading": {"stop": "never"}})


def test_fem_damping_adapts_within_its_bounds():
    """Adaptive damping: doubled per failed small increment up to ``max_scale``, relaxed by
    0.8 per easy increment down to the set factor; the tangent and the dissipation use
    the current multiple, and the summary reports the largest."""
    from fem.core.mesh import substrate_mesh
    from fem.physics.damping import ViscousDamping

    mesh = substrate_mesh(4e-6, 2e-6, 1e-6, (-2e-6, 2e-6), 2e-6)
    d = ViscousDamping(mesh, 10.0, max_scale=16.0)
    d.update(0.1)
    u = np.full(mesh.n_dofs, 1e-9)
    w0 = d.evaluate(u).matrix.copy()
    for _ in range(6):
        d.adapt(True)
    assert d.scale == 16.0 and d.scale_max == 16.0
    np.testing.assert_allclose(d.evaluate(u).matrix, 16 * w0)
    d.adapt(False)
    assert d.scale == pytest.approx(12.8)
    for _ in range(30):
        d.adapt(False)
    assert d.scale == 1.0 and d.scale_max == 16.0
    assert ViscousDamping(mesh, 10.0).max_scale == 1.0  # fixed unless asked
    b = build(scene(interface=INTERFACE, damping={"factor": 0.01, "max_scale": 8}))
    assert b.extras["damping"].max_scale == 8.0
