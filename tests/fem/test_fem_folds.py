"""Fold / no-fold outcomes on a coarse mesh (h = 0.5 um, 80 x 30 um substrate, elastic
1.89 kPa, depth 0.4R, delta_f = 2 um, K = 2e11 N/m^3): the interfacial strength decides.

The full paper cases (200 x 50 um, h down to 0.2 um, long slides) are benchmarks
(``benchmarks/bench_fem_physics.py``, results in ``docs/benchmarks.md``).
"""

import numpy as np
import pytest

from fem.post.output import Recorder, summary
from fem.problem.scene import Scene, build, make_path
from fem.solve.solver import run

R = 8.5e-6


def coarse(sigma, slide, run_to, h=0.5e-6, interface=(), damping=(), hook=None, solver=()):
    d = {
        "geometry": {"radius": R, "substrate_width": 80e-6, "substrate_thickness": 30e-6},
        "material": {"shear_modulus": 1.89e3, "bulk_ratio": 2000},
        "loading": {"depth": 0.4 * R, "approach_speed": 1e-6, "hold": 17.0,
                    "slide_speed": 1e-6, "slide_distance": slide},
        "mesh": {"surface_element": h, "growth": 1.25, "max_element": 3e-6,
                 "fine_margin": 3e-6, "fine_depth": 5e-6},
        "interface": {"sigma_max": sigma, "delta_f": 2e-6, "stiffness": 2e11,
                      "tangent": "implex", **dict(interface)},
        "damping": {"factor": 0.01, **dict(damping)},
        "solver": {"initial_increment": 0.2, "max_increment": 0.05, "rtol": 1e-4,
                   "min_increment": 1e-9, "max_iterations": 20, **dict(solver)},
    }
    sc = Scene.from_dict(d)
    b = build(sc)  # mesh of the long slide, path cut short
    b.path = make_path(sc.updated({"loading": {"slide_distance": run_to}}))
    b.probe.path = b.path
    b.folds.position = b.path.position
    rec = Recorder(b)

    def on_converged(t, u, iterations):
        if hook is not None:
            hook(b, t, u)
        return rec(t, u, iterations)

    res = run(b.model, b.path, b.options, on_converged=on_converged)
    assert res.success, res.message
    assert np.all(np.isfinite(res.u)) and b.solid.fields(res.u)["J_min"].min() > 0
    return b, summary(b, res, rec), rec.history()


def test_fem_folds_strong_interface_folds_at_the_leading_edge():
    # to 13 um: the fold nucleates at about 9.9 um and is 1.28 um at the end. A run to
    # 11 um ended with the fold 1.001 um against the 1 um threshold, an outcome that
    # rounding decided (the compiled kernel's run touched 2.5 um later and had 0.70 um)
    b, s, h = coarse(8e3, 16e-6, 13e-6)
    assert s["fold_detected"]
    nuc = next(e for e in s["fold_events"] if e["event"] == "nucleation")
    assert nuc["fold_x_m"] > nuc["x_m"] + 0.5 * R  # ahead of the probe: the leading edge
    assert s["fold_size_max_m"] >= s["fold_threshold_m"]
    assert h[-1, 7] == pytest.approx(max(h[:, 7]), rel=0.5)  # history column fold_size_m
    assert s["fold_before_peak"] and s["fold_size_at_peak_m"] > 0  # F_L still rising


def test_fem_folds_weak_interface_slips_without_folding():
    b, s, h = coarse(2.5e3, 16e-6, 4.5e-6)
    assert not s["fold_detected"]
    assert s["fold_size_raw_max_m"] < s["fold_threshold_m"]
    assert s["fold_before_peak"] is False and s["fold_size_at_peak_m"] < s["fold_threshold_m"]


def test_fem_folds_rebonding_fold_reaches_the_trailing_edge():
    """Hard case: with the re-bonding interface (``reversible``) the contact advances over
    a fold born at the leading edge. In a slip of F_L its centre passes behind the probe
    centre, it is carried back to the contact's trailing edge and opens there (the
    paper's trailing-edge release, Fig. 2a.3-4); the run passes that snap without NaN or
    inverted elements (8 kPa, h = 1 um, 80 x 30 um; measured: nucleation at 14.15 um,
    5.2 um ahead of the probe, under the probe at 17.12 um with F_L 1944 -> 1056 nN, its
    rear end up to 1.2 um past the contact's trailing edge (4.9 um behind the centre),
    opened at 17.65 um; the adaptive damping reaches 256x, so ``max_scale = 64`` stops at the
    minimum increment at 17.11 um; docs/benchmarks.md).
    """
    from fem.physics.folds import fold_spans

    track = []  # probe x, largest fold's centre - probe x, and fold / contact rear ends

    def hook(b, t, u):
        c = b.path.position(t)[0]
        folds = b.folds.measure(u)
        if not folds:
            return
        sc = b.folds.selfcontact
        x = sc.positions(u)
        spans = [(x[i:j + 1, 0].min(), x[i:j + 1, 0].max(), size)
                 for i, j, size in fold_spans(*sc.active_pairs(u)[:2], x)]
        gap = b.probe.gaps(u)[0]
        touching = (b.probe.X[:, 0] + u[b.probe.dofs][:, 0])[gap < 0.02e-6]
        behind = [(lo, hi) for lo, hi, size in spans if hi < c and size >= 0.5e-6]
        track.append((c, max(folds)[1] - c, min((lo for lo, hi in behind), default=np.inf),
                      touching.min() if len(touching) else np.nan))

    b, s, h = coarse(8e3, 26e-6, 18e-6, h=1e-6, interface={"reversible": True},
                     damping={"max_scale": 1024}, hook=hook)
    events = {e["event"]: e for e in reversed(s["fold_events"])}  # the first of each
    nuc, under, rel = events["nucleation"], events["under_probe"], events["release"]
    assert nuc["fold_x_m"] > nuc["x_m"] + 0.5 * R  # born at the leading edge
    assert under["fold_x_m"] < under["x_m"] < 18e-6  # then behind the probe centre
    # the fold ahead went under, not a new fold behind: it was ahead just before
    assert any(d > 0 for x, d, *_ in track if under["x_m"] - 1e-6 < x < under["x_m"])
    # carried back to the trailing edge: a fold behind the centre ends past the last
    # node touching the probe, and it opens there
    reach = [(x, rear - edge) for x, _, rear, edge in track if under["x_m"] <= x < rel["x_m"]]
    assert min(d for _, d in reach) < 0
    assert rel["trailing"] and rel["fold_x_m"] < rel["x_m"] - 0.5 * R
    assert under["x_m"] < rel["x_m"] < 18e-6
    slide = h[:, 1] > 0
    assert h[slide, 4][-1] < 0.7 * h[slide, 4].max()  # F_L slipped as the fold went under
    assert s["damping_scale_max"] > 64  # the snap needed more than the paper scenes' 64x


class _ScriptedContact:
    """Stand-in for the self-contact item: step ``u[0]`` has the given (slave, segment)
    pairs on a straight surface of 0.4 um segments."""

    def __init__(self, script):
        self.script = script

    def active_pairs(self, u):
        pairs = np.array(self.script[int(u[0])], dtype=int).reshape(-1, 2)
        return pairs[:, 0], pairs[:, 1]

    def positions(self, u):
        return np.stack([np.arange(20) * 0.4e-6, np.zeros(20)], 1)


def test_fem_fold_tracker_release_needs_the_fold_to_stay_open():
    """A fold whose mouth contact flickers open for one increment is not released; it is
    released where it opened for good, once it stayed open over the threshold's travel,
    and only after it passed under the probe (ahead of the probe it has reopened)."""
    from fem.physics.folds import FoldTracker

    fold = [(8, 4)]  # encloses surface 4..8 (x 1.6-3.2 um): a 0.8 um fold
    script = [[]] * 3 + [fold] * 4 + [[]] + [fold] * 3 + [[]] * 12
    for start, name in ((5e-6, "release"), (-5e-6, "reopened")):
        tr = FoldTracker(_ScriptedContact(script),
                         lambda t, s0=start: (s0 + t * 0.1e-6, 0.0), h=0.4e-6)
        assert tr.threshold == pytest.approx(0.8e-6)
        for step in range(len(script)):
            tr(float(step), np.array([step]))
            if step == 18:  # open since step 11 for 0.7 um < 0.8 um of travel: pending
                assert tr.first(name) is None
                s = tr.summary()
                assert s["fold_events"][-1]["event"] == name
                assert s["fold_events"][-1]["confirmed"] is False
        names = [e["event"] for e in tr.events]
        assert names.count("nucleation") == 1 and names.count(name) == 1
        assert names.count("release") + names.count("reopened") == 1
        assert tr.first("nucleation")["x_m"] == pytest.approx(start + 0.3e-6)
        assert tr.first(name)["x_m"] == pytest.approx(start + 1.1e-6)  # not the flicker
        assert tr.summary()["fold_size_max_m"] == pytest.approx(0.8e-6)
        released = tr.summary()["fold_release_x_m"]
        assert (released is None) == (name == "reopened")


def test_fem_fold_tracker_new_fold_ahead_does_not_hide_a_release_behind():
    """The tracked fold passes behind the probe centre and opens while a new fold forms
    ahead: the first is released (at the trailing edge) where it opened, and the new one
    is nucleated after it, not taken for the first closing again."""
    from fem.physics.folds import FoldTracker

    first, second = [(8, 4)], [(18, 14)]  # 0.8 um folds centred at 2.4 and 6.4 um
    script = [[]] * 3 + [first] * 9 + [[]] * 2 + [second] * 12
    tr = FoldTracker(_ScriptedContact(script), lambda t: (1.5e-6 + t * 0.1e-6, 0.0),
                     h=0.4e-6)
    for step in range(len(script)):
        tr(float(step), np.array([step]))
    assert [e["event"] for e in tr.events] == ["contact", "nucleation", "under_probe",
                                               "release", "nucleation"]
    nuc1, under, rel, nuc2 = tr.events[1:]
    assert nuc1["x_m"] == pytest.approx(1.8e-6) and under["x_m"] == pytest.approx(2.5e-6)
    assert rel["trailing"] and rel["x_m"] == pytest.approx(2.7e-6)  # where it opened
    assert rel["fold_x_m"] == pytest.approx(2.4e-6)
    assert nuc2["x_m"] == pytest.approx(3.6e-6) and nuc2["fold_x_m"] == pytest.approx(6.4e-6)
    assert tr.summary()["fold_release_x_m"] == pytest.approx(2.7e-6)


def test_fem_fold_tracker_fold_opening_in_the_slip_is_a_release():
    """Ahead of the probe centre, a fold that opens while the lateral force has dropped
    more than ``slip_drop`` below its peak is released by slip (the paper: F_L drops
    precipitously and the surface unfolds); with the force held up it has reopened."""
    from fem.physics.folds import FoldTracker

    fold = [(8, 4)]
    script = [[]] * 3 + [fold] * 6 + [[]] * 12  # opens at step 9
    for drop, name in ((0.6, "release"), (0.1, "reopened")):
        force = [1.0 + step for step in range(9)] + [9.0 * (1 - drop)] * 12
        tr = FoldTracker(_ScriptedContact(script), lambda t: (-5e-6 + t * 0.1e-6, 0.0),
                         h=0.4e-6)
        for step in range(len(script)):
            tr(float(step), np.array([step]), lateral_force=force[step])
        opened = [e for e in tr.events if e["event"] in ("release", "reopened")]
        assert [e["event"] for e in opened] == [name]
        assert opened[0]["slip"] is (name == "release") and opened[0]["trailing"] is False
        assert opened[0]["x_m"] == pytest.approx(-5e-6 + 0.9e-6)
        released = tr.summary()["fold_release_x_m"]
        assert (released is None) == (name == "reopened")


def test_fem_folds_fold_before_the_peak_then_released_by_the_slip():
    """Hard case: a fold that forms at the leading edge, carries F_L to its peak and opens
    when the interface slips (the paper's release at F_peak), followed through its
    release without NaN or inverted elements. The paper's 5.5 kPa scene at 0.4 um on a
    120 x 40 um substrate (measured with the code of issue 19: nucleation 8.87 um, F_peak
    802 nN at 10.97 um with a 2.96 um fold, opened by slip at 11.12 um, the run stopped at
    11.92 um once the release was confirmed; 941 increments, 3762 Newton iterations)."""
    from pathlib import Path

    from fem.problem.scene import load_scene

    sc = load_scene(Path(__file__).parents[2] / "fem" / "scenes" / "paper_fig5_sigma5p5.toml")
    sc = sc.updated({"mesh": {"surface_element": 0.4e-6, "max_element": 3e-6},
                     "geometry": {"substrate_width": 120e-6, "substrate_thickness": 40e-6},
                     "loading": {"slide_distance": 16e-6, "stop": "release"},
                     "solver": {"min_increment": 1e-7}})
    b = build(sc)
    rec = Recorder(b)
    res = run(b.model, b.path, b.options, on_converged=rec)
    assert res.success and res.message.endswith("first fold released"), res.message
    assert np.all(np.isfinite(res.u)) and b.solid.fields(res.u)["J_min"].min() > 0
    s, h = summary(b, res, rec), rec.history()
    nuc = next(e for e in s["fold_events"] if e["event"] == "nucleation")
    rel = next(e for e in s["fold_events"] if e["event"] == "release")
    assert nuc["fold_x_m"] > nuc["x_m"] + 0.5 * R  # ahead of the probe: the leading edge
    assert s["fold_before_peak"] and s["fold_size_at_peak_m"] >= s["fold_threshold_m"]
    assert rel["slip"] and not rel["trailing"]  # opened ahead of the probe, in the slip
    assert nuc["x_m"] < s["x_peak_m"] < rel["x_m"] == s["fold_release_x_m"]
    slide = h[:, 1] > 0
    assert h[slide, 4].max() == pytest.approx(s["F_peak_N"])  # the peak before the release
    assert h[-1, 4] < 0.5 * s["F_peak_N"]  # F_L dropped precipitously
    assert s["fold_size_max_m"] > 2e-6


def test_fem_folds_relaxation_passes_the_snap_the_damping_cannot():
    """Hard case: the re-bonding fold's snap under the probe (the scene of the trailing-edge
    test) with the paper scenes' adaptive damping of at most 64x stops at the minimum
    increment at x = 17.11 um (measured: 'increment 8.5e-10 s below the minimum'). With
    the pseudo-transient relaxation for increments that Newton fails below
    ``relax_below`` of the largest, the same damping passes it (measured: 52 s to 18 um,
    F_L 1945 -> 1276 nN with a 6.9 um fold under the probe)."""
    b, s, h = coarse(8e3, 26e-6, 17.4e-6, h=1e-6, interface={"reversible": True},
                     damping={"max_scale": 64}, solver={"relax_below": 0.01})
    events = {e["event"]: e for e in reversed(s["fold_events"])}
    assert events["nucleation"]["x_m"] < events["under_probe"]["x_m"] < 17.3e-6
    assert s["relaxed_increments"] > 0 and s["damping_scale_max"] <= 64
    slide = h[:, 1] > 0
    assert h[slide, 4][-1] < 0.7 * h[slide, 4].max()
