"""The 1-point hybrid element with hourglass control (``[mesh] element = "q1p0r"``).

Verified like the Q1/P0 core: tangent and energy by finite differences (also under a
large rotation), objectivity of the hourglass energy, the patch test, pure bending of a
one-element-thick beam (the bending-exact hourglass stiffness), Hertz line contact, the
FElupe indentation, and Prony support.
"""

import json

import numpy as np
import pytest
import scipy.sparse as sp
from fem_test_meshes import distorted_mesh

from fem.core.mesh import Mesh
from fem.physics.hourglass import HourglassControl, hourglass_vectors
from fem.physics.material import neo_hooke_isochoric
from fem.physics.solid import NearlyIncompressibleSolid, ReducedIntegrationSolid
from fem.post.output import Recorder, summary
from fem.problem.scene import Scene, build
from fem.solve.solver import Model, SolverOptions, newton, run

R, MU = 8.5e-6, 1.89e3


def _rotate(m: Mesh, u: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    x = (m.points + u.reshape(-1, 2)) @ np.array([[c, -s], [s, c]]).T
    return (x - m.points).ravel()


@pytest.mark.parametrize("angle", [0.0, 0.9])
def test_fem_reduced_tangent_and_energy_consistent(angle):
    m = distorted_mesh()
    solid = ReducedIntegrationSolid(m, 1.0, 100.0)
    rng = np.random.default_rng(1)
    u = _rotate(m, 0.03 * rng.standard_normal(m.n_dofs), angle)
    ev = solid.evaluate(u)
    assert solid.energies(u)["hourglass"] > 1e-4 * solid.energies(u)["strain"]
    K = sp.coo_matrix((ev.matrix, solid.pattern()), shape=(m.n_dofs,) * 2).tocsr()
    v = rng.standard_normal(m.n_dofs)
    eps = 1e-6
    ep, em = solid.evaluate(u + eps * v, False), solid.evaluate(u - eps * v, False)
    assert (ep.energy - em.energy) / (2 * eps) == pytest.approx(ev.vector @ v, rel=1e-7)
    np.testing.assert_allclose((ep.vector - em.vector) / (2 * eps), K @ v, rtol=1e-6,
                               atol=1e-7 * np.abs(K @ v).max())
    assert abs(K - K.T).max() < 1e-10 * abs(K).max()


def test_fem_reduced_hourglass_vanishes_for_affine_and_is_objective():
    m = distorted_mesh()
    hg = HourglassControl(m.points, m.cells, 1.0)
    gamma, _ = hourglass_vectors(m.points, m.cells)
    np.testing.assert_allclose(gamma.sum(1), 0, atol=1e-14)  # translations
    np.testing.assert_allclose(np.einsum("ea,eaI->eI", gamma, m.points[m.cells]), 0,
                               atol=1e-14)  # linear fields
    solid = ReducedIntegrationSolid(m, 1.0, 100.0)
    Fm = np.array([[1.3, 0.4], [-0.2, 0.9]])
    u_aff = (m.points @ (Fm - np.eye(2)).T).ravel()
    assert np.abs(hg.hourglass_vector(u_aff)).max() < 1e-13
    assert solid.energies(u_aff)["hourglass"] < 1e-26
    rng = np.random.default_rng(5)
    u = 0.05 * rng.standard_normal(m.n_dofs)
    e0 = solid.energies(u)
    for angle in (0.5, np.pi / 2, 2.5):
        e = solid.energies(_rotate(m, u, angle))
        assert e["hourglass"] == pytest.approx(e0["hourglass"], rel=1e-12)
        assert e["strain"] == pytest.approx(e0["strain"], rel=1e-12)


def test_fem_reduced_single_hourglass_mode_has_the_bending_energy():
    """A rectangle 2a x 2b with u_x = s h: energy (8/3) mu s^2 b / a (exact beam bending)."""
    a, b, mu, s = 0.7, 0.2, 3.0, 1e-4
    pts = np.array([[-a, -b], [a, -b], [a, b], [-a, b]])
    hg = HourglassControl(pts, np.array([[0, 1, 2, 3]]), mu)
    u = np.zeros(8)
    u[0::2] = s * np.array([1, -1, 1, -1])
    Fc = np.array([[1.0, 0.0, 0.0, 1.0]])
    e, _, _ = hg.evaluate(u, Fc, np.zeros((1, 4, 8)), matrix=False)
    assert e[0] == pytest.approx(8 / 3 * mu * s**2 * b / a, rel=1e-12)
    u = np.zeros(8)
    u[1::2] = s * np.array([1, -1, 1, -1])
    e, _, _ = hg.evaluate(u, Fc, np.zeros((1, 4, 8)), matrix=False)
    assert e[0] == pytest.approx(8 / 3 * mu * s**2 * a / b, rel=1e-12)


@pytest.mark.parametrize("Fbar", [[1.25, 0.3, 0.0, 0.8], [0.7, -0.2, 0.1, 1.0 / 0.7 + 0.03]])
def test_fem_reduced_patch_test_homogeneous_deformation(Fbar):
    """Affine boundary displacements on a distorted mesh give the exact affine solution."""
    m = distorted_mesh()
    mu, kappa = 1.0, 50.0
    solid = ReducedIntegrationSolid(m, mu, kappa)
    F = np.array(Fbar)
    u_exact = (m.points @ (F.reshape(2, 2) - np.eye(2)).T).ravel()
    boundary = np.unique(np.concatenate([m.top, m.bottom, m.left, m.right]))
    fixed = np.concatenate([2 * boundary, 2 * boundary + 1])
    model = Model([solid], m.n_dofs, fixed, linear_solver="superlu")
    u0 = u_exact.copy()
    u0[model.free] += 0.02 * np.random.default_rng(7).standard_normal(model.free.sum())
    res = newton(model, u0, SolverOptions(rtol=1e-12, force_floor=1e-12, max_iterations=20))
    assert res.success, res.message
    np.testing.assert_allclose(res.u, u_exact, atol=1e-10)
    _, P_iso, _ = neo_hooke_isochoric(F, mu, tangent=False)
    J = F[0] * F[3] - F[1] * F[2]
    P = P_iso + kappa * (J - 1) * np.array([F[3], -F[2], -F[1], F[0]])
    np.testing.assert_allclose(solid.fields(res.u)["Jbar"], J, rtol=1e-12)
    r = solid.evaluate(res.u, matrix=False).vector.reshape(-1, 2)
    height = m.ys[-1] - m.ys[0]
    np.testing.assert_allclose(r[m.right].sum(axis=0), [P[0] * height, P[2] * height],
                               rtol=1e-9, atol=1e-12)
    assert solid.energies(res.u)["hourglass"] < 1e-20


def _beam(element_cls, n=10, L=10.0, c=0.5, theta=1e-3, mu=1.0):
    """Pure bending of a one-element-thick beam: end rotation theta prescribed."""
    xs, ys = np.linspace(0, L, n + 1), np.array([-c, c])
    X, Y = np.meshgrid(xs, ys)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    cells = np.array([[i, i + 1, n + 2 + i, n + 1 + i] for i in range(n)])
    m = Mesh(pts, cells, xs, ys)
    solid = element_cls(m, mu, 1e4 * mu)
    left, right = np.array([0, n + 1]), np.array([n, 2 * n + 1])
    fixed = np.concatenate([2 * left, [1], 2 * right])
    u0 = np.zeros(m.n_dofs)
    u0[2 * right] = -theta * pts[right, 1]
    model = Model([solid], m.n_dofs, fixed, linear_solver="superlu")
    res = newton(model, u0, SolverOptions(rtol=1e-12, force_floor=1e-14, max_iterations=20))
    assert res.success, res.message
    r = solid.evaluate(res.u, matrix=False).vector.reshape(-1, 2)
    moment = -(r[right, 0] * pts[right, 1]).sum()
    return res.u.reshape(-1, 2)[right, 1].mean(), moment


def test_fem_reduced_pure_bending_one_element_thick_is_exact():
    """Beam theory (exact for pure bending): kappa = theta / L, M = E' I kappa with
    E' = 4 mu (plane strain, incompressible), tip deflection kappa L^2 / 2. The
    bending-exact hourglass stiffness gets both with one element through the depth.
    Q1/P0 with one square element through the depth is too soft: its hourglass energy
    is mu (16 b / (9 a) + 4 a / (3 b)) s^2 / 2 against (8/3) mu s^2 b / a, i.e. 7/12 of
    the moment (the mean dilatation leaves the linearly varying volume change free)."""
    L, c, theta, mu = 10.0, 0.5, 1e-3, 1.0
    kappa = theta / L
    m_exact = 4 * mu * (2 * c) ** 3 / 12 * kappa
    tip, moment = _beam(ReducedIntegrationSolid, L=L, c=c, theta=theta, mu=mu)
    assert tip == pytest.approx(kappa * L**2 / 2, rel=0.01)
    assert moment == pytest.approx(m_exact, rel=0.01)
    _, moment_q1p0 = _beam(NearlyIncompressibleSolid, L=L, c=c, theta=theta, mu=mu)
    assert moment_q1p0 == pytest.approx(7 / 12 * m_exact, rel=0.01)


def test_fem_reduced_element_key_and_bad_name():
    d = {"geometry": {"radius": R, "substrate_width": 40e-6, "substrate_thickness": 20e-6},
         "material": {"shear_modulus": MU},
         "loading": {"depth": 1e-6, "approach_speed": 1e-6, "hold": 0.0, "slide_speed": 1e-6,
                     "slide_distance": 0.0},
         "mesh": {"surface_element": 2e-6, "element": "q1p0r"}}
    solid = build(Scene.from_dict(d)).solid
    assert isinstance(solid, ReducedIntegrationSolid)
    d["mesh"]["hourglass_scale"] = 2.5
    np.testing.assert_allclose(build(Scene.from_dict(d)).solid.hourglass.H,
                               2.5 * solid.hourglass.H, rtol=1e-14)
    d["mesh"]["hourglass_scale"] = 0.0
    with pytest.raises(ValueError, match=r"hourglass_scale"):
        build(Scene.from_dict(d))
    d["mesh"]["hourglass_scale"] = 1.0
    d["mesh"]["element"] = "cpe4"
    with pytest.raises(ValueError, match=r"\[mesh\] element"):
        build(Scene.from_dict(d))


HERTZ = {
    "geometry": {"radius": R, "substrate_width": 200e-6, "substrate_thickness": 50e-6},
    "material": {"shear_modulus": MU, "bulk_ratio": 5000},
    "loading": {"depth": 0.15e-6, "approach_speed": 1e-6, "hold": 0.0, "slide_speed": 1e-6,
                "slide_distance": 0.0},
    "mesh": {"surface_element": 0.08e-6, "fine_margin": 0.3e-6, "fine_depth": 1.5e-6,
             "growth": 1.3, "element": "q1p0r"},
    "solver": {"initial_increment": 0.075, "max_increment": 0.075, "rtol": 1e-8},
}


def test_fem_reduced_hertz_half_width_and_peak_pressure():
    """As tests/fem/test_fem_hertz.py for Q1/P0 (measured: a 0.6 %, p0 0.14 % off)."""
    built = build(Scene.from_dict(HERTZ))
    rec = Recorder(built)
    result = run(built.model, built.path, built.options, on_converged=rec)
    assert result.success, result.message
    _, P = built.probe.line_force(result.u)
    a_hertz = np.sqrt(P * R / (np.pi * MU))
    p0_hertz = 2 * MU * a_hertz / R
    x, p = built.probe.pressure(result.u)
    sel = p > 0.2 * p.max()
    slope, intercept = np.polyfit(x[sel] ** 2, p[sel] ** 2, 1)
    p0_fit, a_fit = np.sqrt(intercept), np.sqrt(-intercept / slope)
    assert a_fit == pytest.approx(a_hertz, rel=0.02)
    assert p0_fit == pytest.approx(p0_hertz, rel=0.02)
    assert p.max() == pytest.approx(p0_hertz, rel=0.02)
    s = summary(built, result, rec)
    assert s["element"] == "q1p0r"
    assert 0 < s["hourglass_energy_fraction_final"] < 0.02


def test_fem_reduced_normal_force_matches_felupe():
    """FElupe's Q1/P0 on the same mesh, indentation to 0.4R (measured: 0.30 % at most)."""
    pytest.importorskip("felupe", reason="FElupe (extra 'test') is not installed")
    from fem.apps.crosscheck import felupe_indentation

    scene = Scene.from_dict({
        "geometry": {"radius": R, "substrate_width": 200e-6, "substrate_thickness": 50e-6},
        "material": {"shear_modulus": MU, "bulk_ratio": 5000},
        "loading": {"depth": 0.4 * R, "approach_speed": 1e-6, "hold": 0.0, "slide_speed": 1e-6,
                    "slide_distance": 0.0},
        "mesh": {"surface_element": 0.5e-6, "growth": 1.3, "element": "q1p0r"},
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
    assert depth[-1] == pytest.approx(0.4 * R) and len(depth) >= 10
    np.testing.assert_allclose(force, ref.normal_force, rtol=0.01)
    assert force[-1] > 0.01
    e = built.solid.energies(result.u)
    assert 0 < e["hourglass"] < 0.02 * e["strain"]


def test_fem_reduced_prony_zero_moduli_equal_elastic_and_relaxes(tmp_path):
    base = {
        "geometry": {"radius": R, "substrate_width": 80e-6, "substrate_thickness": 30e-6},
        "material": {"shear_modulus": MU, "bulk_ratio": 2000},
        "loading": {"depth": 0.4 * R, "approach_speed": 1e-6, "hold": 17.0,
                    "slide_speed": 1e-6, "slide_distance": 0.0},
        "mesh": {"surface_element": 1e-6, "growth": 1.25, "max_element": 3e-6,
                 "fine_margin": 3e-6, "fine_depth": 5e-6, "element": "q1p0r"},
        "solver": {"initial_increment": 0.2, "max_increment": 0.1, "rtol": 1e-4,
                   "min_increment": 1e-9, "max_iterations": 20},
    }

    def go(**material):
        d = json.loads(json.dumps(base))
        d["material"].update(material)
        b = build(Scene.from_dict(d))
        rec = Recorder(b)
        res = run(b.model, b.path, b.options, on_converged=rec)
        assert res.success, res.message
        return b, res, rec.history()

    modes = {"zero": [0.0, 0.0], "fit": [2 * MU]}
    for name, G in modes.items():
        (tmp_path / f"{name}.json").write_text(json.dumps({
            "schema": "afmconfocal.prony/1", "modulus": "G", "G_inf_Pa": MU,
            "modes": [{"G_Pa": g, "tau_s": 2.0 * (i + 1)} for i, g in enumerate(G)]}))
    _, ref, h_ref = go()
    b, res, _ = go(prony=str(tmp_path / "zero.json"))
    assert "viscoelastic" in b.extras
    assert np.abs(res.u - ref.u).max() <= 1e-8 * np.abs(ref.u).max()
    b, res, h = go(prony=str(tmp_path / "fit.json"))
    assert np.all(np.isfinite(res.u))
    end_app = np.flatnonzero(np.isclose(h[:, 0], 3.4))[0]
    assert h[end_app, 3] > 1.3 * h_ref[-1, 3]  # instantaneous modulus 3 mu
    assert h[-1, 3] == pytest.approx(h_ref[-1, 3], rel=0.02)  # relaxed to G_inf


def test_fem_reduced_strong_interface_slide_stays_sound():
    """The coarse 8 kPa scene of tests/fem/test_fem_folds.py (h = 0.5 um, 80 x 30 um)
    slid to 11 um with the 1-point element: a crease in self-contact grows at the leading
    edge; no NaN, no corner of any element inverted, and the hourglass energy stays below
    2 % of the strain energy (measured 0.67 %). The full run through the fold snap (16 um,
    about 9 min on a shared 2-core machine) is benchmarks/bench_fem_element.py."""
    from fem.problem.scene import make_path

    d = {
        "geometry": {"radius": R, "substrate_width": 80e-6, "substrate_thickness": 30e-6},
        "material": {"shear_modulus": MU, "bulk_ratio": 2000},
        "loading": {"depth": 0.4 * R, "approach_speed": 1e-6, "hold": 17.0,
                    "slide_speed": 1e-6, "slide_distance": 16e-6},
        "mesh": {"surface_element": 0.5e-6, "growth": 1.25, "max_element": 3e-6,
                 "fine_margin": 3e-6, "fine_depth": 5e-6, "element": "q1p0r"},
        "interface": {"sigma_max": 8e3, "delta_f": 2e-6, "stiffness": 2e11},
        "damping": {"factor": 0.01},
        "solver": {"initial_increment": 0.2, "max_increment": 0.05, "rtol": 1e-4,
                   "min_increment": 1e-9, "max_iterations": 20},
    }
    sc = Scene.from_dict(d)
    b = build(sc)  # the mesh of the 16 um slide, the path cut short
    sc = sc.updated({"loading": {"slide_distance": 11e-6}})
    b.path = make_path(sc)
    b.probe.path = b.path
    b.folds.position = b.path.position
    rec = Recorder(b)
    res = run(b.model, b.path, b.options, on_converged=rec)
    assert res.success, res.message
    assert np.all(np.isfinite(res.u)) and b.solid.min_det_F(res.u) > 0
    s = summary(b, res, rec)
    assert s["element"] == "q1p0r"
    assert 0 < s["hourglass_energy_fraction_max"] < 0.02
    assert s["fold_size_at_peak_m"] > b.mesh.h_min / 2  # self-contact at the leading edge


def test_fem_reduced_stiff_layer_tangent_and_hourglass():
    """The surface layer item with the 1-point rule carries its own hourglass stiffness,
    (ratio - 1) mu times the cell's fraction in the layer; tangent by finite differences."""
    from fem.physics.layer import StiffLayer

    m = distorted_mesh()
    layer = StiffLayer(m, 1.0, 0.6, 20.0, element="q1p0r")
    assert layer.hourglass is not None and len(layer.cells) < m.n_cells
    rng = np.random.default_rng(2)
    u = _rotate(m, 0.03 * rng.standard_normal(m.n_dofs), 0.4)
    ev = layer.evaluate(u)
    K = sp.coo_matrix((ev.matrix, layer.pattern()), shape=(m.n_dofs,) * 2).tocsr()
    v = rng.standard_normal(m.n_dofs)
    eps = 1e-6
    ep, em = layer.evaluate(u + eps * v, False), layer.evaluate(u - eps * v, False)
    assert (ep.energy - em.energy) / (2 * eps) == pytest.approx(ev.vector @ v, rel=1e-7)
    np.testing.assert_allclose((ep.vector - em.vector) / (2 * eps), K @ v, rtol=1e-6,
                               atol=1e-7 * np.abs(K @ v).max())
    full = StiffLayer(m, 1.0, 0.6, 20.0)
    assert full.hourglass is None and full.geometry.dV.shape[1] == 4
