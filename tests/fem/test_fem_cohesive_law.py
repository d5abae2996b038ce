"""The open choices of the cohesive law (``[interface]`` keys, fem.physics.cohesive.MixedModeLaw)
against analytic single-point traction-separation responses, and the default law
reproducing the previous implementation's numbers."""

import numpy as np
import pytest

from fem.physics.cohesive import DEFAULT_LAW, MixedModeLaw, bilinear_traction
from fem.problem.scene import Scene, build

S, DF, K = 5.5e3, 2e-6, 2e11
GI = 0.5 * S * DF


def monotonic(dn_path, ds_path, law, sigma=S, history=False):
    """Tractions, potential and damage along a path of one point. ``history``: drive it
    step by step, committing the history; else all points at once from a virgin state
    (the same on a monotonic proportional path, where the history is the current state)."""
    if not history:
        z = np.zeros(len(dn_path))
        Tn, Ts, psi, _, D, _ = bilinear_traction(np.asarray(dn_path, float),
                                                 np.asarray(ds_path, float), z, z, z,
                                                 sigma, DF, K, law=law)
        return np.column_stack([Tn, Ts, psi, D])
    dmax = D = Dv = np.zeros(1)
    out = []
    for dn, ds in zip(dn_path, ds_path, strict=True):
        Tn, Ts, psi, dmax, D, Dv = bilinear_traction(np.array([dn]), np.array([ds]), dmax, D,
                                                     Dv, sigma, DF, K, law=law)
        out.append((Tn[0], Ts[0], psi[0], D[0]))
    return np.array(out)


def released(path_n, path_s, r):
    """Work of the tractions along the path (J/m^2): all of it is released at D = 1."""
    return np.trapezoid(r[:, 0], path_n) + np.trapezoid(r[:, 1], path_s)


@pytest.mark.parametrize("law", [DEFAULT_LAW, MixedModeLaw(evolution="bk", bk_exponent=1.45,
                                                           shear_fracture_ratio=3.0),
                                 MixedModeLaw(shear_strength_ratio=0.5,
                                              shear_stiffness_ratio=0.25,
                                              initiation="quadratic")])
def test_fem_cohesive_law_mode_one_curve_and_energy(law):
    """Pure opening: the shear options change nothing; peak sigma at sigma/K, linear
    softening T = sigma (delta_f - d)/(delta_f - d0), G_Ic = sigma delta_f / 2."""
    d = np.linspace(0, 1.2 * DF, 24001)
    r = monotonic(d, 0 * d, law)
    np.testing.assert_allclose(monotonic(d[::40], 0 * d[::40], law, history=True), r[::40],
                               rtol=1e-12, atol=1e-12 * S)
    d0 = S / K
    ref = np.where(d <= d0, K * d, np.clip(S * (DF - d) / (DF - d0), 0, None))
    np.testing.assert_allclose(r[:, 0], ref, atol=1e-9 * S)
    assert released(d, 0 * d, r) == pytest.approx(GI, rel=1e-4)
    assert r[-1, 3] == 1.0 and r[-1, 2] == pytest.approx(GI, rel=1e-6)


@pytest.mark.parametrize("evolution, G_II", [("displacement", None), ("bk", 3.0)])
def test_fem_cohesive_law_mode_two_strength_stiffness_and_energy(evolution, G_II):
    """Pure shear with tau = 0.5 sigma, K_ss = 0.25 K: onset at tau / K_ss with peak tau;
    released energy tau delta_f / 2 (displacement) or G_IIc = 3 G_Ic (BK)."""
    law = MixedModeLaw(shear_strength_ratio=0.5, shear_stiffness_ratio=0.25,
                       evolution=evolution, shear_fracture_ratio=G_II or 1.0)
    tau, Ks = 0.5 * S, 0.25 * K
    d = np.linspace(0, 14 * DF, 28001)
    r = monotonic(0 * d, -d, law)  # negative slip: the law is odd in d_s
    k = np.argmax(np.abs(r[:, 1]))
    assert np.abs(r[k, 1]) == pytest.approx(tau, rel=1e-3)
    assert d[k] == pytest.approx(tau / Ks, rel=1e-3)
    np.testing.assert_allclose(r[: k // 2, 1], -Ks * d[: k // 2], rtol=1e-12)
    G = released(0 * d, -d, r)
    expect = 0.5 * tau * DF if evolution == "displacement" else 3.0 * GI
    assert G == pytest.approx(expect, rel=1e-3)
    assert r[-1, 3] == 1.0 and np.all(r[:, 0] == 0)


@pytest.mark.parametrize("separation", ["euclidean", "weighted"])
@pytest.mark.parametrize("beta", [0.5, 1.0, 3.0])
def test_fem_cohesive_law_bk_mixed_mode_energy(beta, separation):
    """Proportional loading d_s = beta d_n: the energy released is the BK value
    G_Ic + (G_IIc - G_Ic) B^eta, B = K_ss beta^2 / (K + K_ss beta^2), and the onset
    follows the quadratic criterion (K d_n / sigma)^2 + (K_ss d_s / tau)^2 = 1."""
    rK, rS, eta, rG = 0.5, 0.8, 1.45, 2.5
    law = MixedModeLaw(shear_strength_ratio=rS, shear_stiffness_ratio=rK, initiation="quadratic",
                       evolution="bk", bk_exponent=eta, shear_fracture_ratio=rG,
                       separation=separation)
    Ks, tau = rK * K, rS * S
    t = np.linspace(0, 4 * DF, 20001)
    dn, ds = t, beta * t
    r = monotonic(dn, ds, law)
    B = Ks * beta**2 / (K + Ks * beta**2)
    assert released(dn, ds, r) == pytest.approx(GI + (rG * GI - GI) * B**eta, rel=1e-3)
    onset = 1.0 / np.hypot(K / S, Ks * beta / tau)  # d_n at the quadratic onset
    k = np.flatnonzero(r[:, 3] > 0)[0]  # the first step past the onset
    assert t[k - 1] <= onset < t[k]
    assert r[-1, 3] == 1.0


def test_fem_cohesive_law_max_stress_onset_with_strength_ratio():
    law = MixedModeLaw(shear_strength_ratio=2.0)
    t = np.linspace(0, DF, 20001)
    for beta, onset in [(1.0, S / K), (3.0, 2 * S / (3 * K))]:  # normal- / shear-led
        r = monotonic(t, beta * t, law)
        k = np.flatnonzero(r[:, 3] > 0)[0]
        assert t[k - 1] <= onset * (1 + 1e-12) and onset < t[k]


def test_fem_cohesive_law_damage_under_normal_compression():
    """Slip of a node pressed onto the probe (d_n < 0): by default shear damages it to
    failure (released tau delta_f / 2); with compression_damage = false it stays intact."""
    d = np.linspace(0, 1.2 * DF, 3001)
    r = monotonic(np.full_like(d, -1e-8), d, DEFAULT_LAW)
    assert r[-1, 3] == 1.0 and np.all(r[:, 0] == 0)
    assert released(0 * d, d, r) == pytest.approx(0.5 * S * DF, rel=1e-3)
    r = monotonic(np.full_like(d, -1e-8), d, MixedModeLaw(compression_damage=False))
    assert np.all(r[:, 3] == 0)
    np.testing.assert_allclose(r[:, 1], K * d, rtol=1e-12)
    # opening again afterwards: the frozen history is resumed, damage starts at onset
    law = MixedModeLaw(compression_damage=False)
    path_n = np.concatenate([np.full_like(d, -1e-8), d])
    path_s = np.concatenate([d, np.full_like(d, d[-1])])
    r2 = monotonic(path_n, path_s, law, history=True)
    assert np.all(r2[: len(d), 3] == 0)
    assert r2[-1, 3] == 1.0  # opened with the slip still on: fails in mixed mode
    # the first state out of compression (d_n = 0) lies past delta_f in slip: the frozen
    # damage is released at once
    assert r2[len(d), 3] == 1.0


def test_fem_cohesive_law_default_reproduces_the_previous_numbers():
    """Regression: outputs of the law before the options existed (same inputs, computed
    with that code); the default law must give them to the last bit on one machine,
    compared here to 1e-13."""
    dn = np.array([5e-9, 2e-8, 0.6e-6, 3e-6, -4e-8, 1e-8, 4e-7])
    ds = np.array([2e-9, -3e-8, 0.2e-6, 0.0, 5e-7, 0.0, -2e-7])
    dmax = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 8e-7, 0.0])
    D = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.1])
    Dv = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.45, 0.05])
    ref = {
        "Tn": [1000.0, 3932.2131251737987, 96763.21126795188, 480000.0, 0.0, 888.3650190114067,
               61667.36651965815],
        "Ts": [400.0, -5898.319687760698, 32254.40375598396, 0.0, 80836.50190114067, 0.0,
               -30833.683259829075],
        "psi": [2.9e-06, 0.00012908205273672849, 0.003047051252506809, 0.0055,
                0.002363117870722434, 0.002154201520912555, 0.002384668839289558],
        "dmax": [5.385164807134504e-09, 3.605551275463989e-08, 6.324555320336758e-07, 3e-06,
                 5e-07, 8e-07, 4.472135954999579e-07],
        "D": [0.0, 0.08473359353275134, 0.968199530502005, 1.0, 0.958174904942966,
              0.979087452471483, 0.9457895925213659],
        "Dv": [0.0, 0.01694671870655027, 0.19363990610040102, 0.2, 0.19163498098859322,
               0.5558174904942966, 0.2291579185042732],
    }
    out = bilinear_traction(dn, ds, dmax, D, Dv, 5.5e3, 2e-6, 2e11, 0.2, 0.05)
    explicit = bilinear_traction(dn, ds, dmax, D, Dv, 5.5e3, 2e-6, 2e11, 0.2, 0.05,
                                 MixedModeLaw(1.0, 1.0, "max_stress", "displacement", 2.0,
                                              1.0, "euclidean", True))
    for name, a, b in zip(ref, out, explicit, strict=True):
        np.testing.assert_allclose(a, ref[name], rtol=1e-13, atol=0, err_msg=name)
        np.testing.assert_array_equal(a, b)


def _scene(**interface):
    return Scene.from_dict({
        "geometry": {"radius": 8.5e-6, "substrate_width": 40e-6, "substrate_thickness": 20e-6},
        "material": {"shear_modulus": 1.89e3},
        "loading": {"depth": 1e-6, "approach_speed": 1e-6, "hold": 0.0, "slide_speed": 1e-6,
                    "slide_distance": 0.0},
        "mesh": {"surface_element": 2e-6},
        "interface": {"sigma_max": 3e3, "delta_f": 2e-6, **interface},
    })


def test_fem_cohesive_law_scene_keys():
    assert build(_scene()).item("cohesive").law == DEFAULT_LAW
    b = build(_scene(shear_strength_ratio=0.5, shear_stiffness_ratio=2, evolution="bk",
                     bk_exponent=1.45, compression_damage=False))
    law = b.item("cohesive").law
    assert (law.shear_strength_ratio, law.shear_stiffness_ratio, law.evolution,
            law.bk_exponent, law.compression_damage) == (0.5, 2, "bk", 1.45, False)
    assert b.item("cohesive").Ks == 2 * b.item("cohesive").K
    for bad, match in [({"evolution": "exponential"}, "evolution"),
                       ({"shear_strength_ratio": 0}, "shear_strength_ratio"),
                       ({"compression_damage": "no"}, "compression_damage")]:
        with pytest.raises(ValueError, match=rf"\[interface\] {match}"):
            build(_scene(**bad))


def _slide(tangent, compression_damage):
    from fem.post.output import Recorder, summary
    from fem.solve.solver import run

    sc = Scene.from_dict({
        "geometry": {"radius": 8.5e-6, "substrate_width": 60e-6, "substrate_thickness": 20e-6},
        "material": {"shear_modulus": 1.89e3, "bulk_ratio": 2000},
        "loading": {"depth": 3.4e-6, "approach_speed": 1e-6, "hold": 0.0, "slide_speed": 1e-6,
                    "slide_distance": 2e-6},
        "mesh": {"surface_element": 1e-6, "growth": 1.25, "max_element": 3e-6,
                 "fine_margin": 3e-6, "fine_depth": 5e-6},
        "interface": {"sigma_max": 3e3, "delta_f": 1e-6, "tangent": tangent,
                      "shear_strength_ratio": 0.6, "shear_stiffness_ratio": 0.5,
                      "initiation": "quadratic", "evolution": "bk", "bk_exponent": 1.45,
                      "shear_fracture_ratio": 2.0, "separation": "weighted",
                      "compression_damage": compression_damage},
        "damping": {"factor": 0.01},
        "solver": {"initial_increment": 0.2, "max_increment": 0.1, "rtol": 1e-4,
                   "min_increment": 1e-9, "max_iterations": 25},
    })
    b = build(sc)
    rec = Recorder(b)
    res = run(b.model, b.path, b.options, on_converged=rec)
    assert res.success, res.message
    assert np.all(np.isfinite(res.u))
    return summary(b, res, rec), b.item("cohesive")


def test_fem_cohesive_law_options_run_through_a_slide():
    """Indent and slide 2 um with every option away from its default (coarse 1 um mesh,
    3 kPa, delta_f 1 um): the runs converge and stay finite; the bonded nodes are pressed
    onto the probe, so with compression_damage = false nothing is damaged yet, while
    with true shear starts to damage them (measured: D_max 0.006)."""
    s_on, c_on = _slide("implex", True)
    s_off, c_off = _slide("implex", False)
    assert s_on["cohesive_dissipation_J_per_m"] > 0 and c_on.D.max() > 0
    assert s_off["cohesive_dissipation_J_per_m"] == 0 and c_off.D.max() == 0
    assert s_on["F_peak_N"] > 0 and s_off["F_peak_N"] > 0
    # the finite-difference tangent of the law (the damage is near its onset here, so
    # its size depends on the increments taken: measured D_max 0.11 against 0.006)
    s_c, c_c = _slide("consistent", True)
    assert 0 < c_c.D.max() < 1 and s_c["cohesive_dissipation_J_per_m"] > 0
