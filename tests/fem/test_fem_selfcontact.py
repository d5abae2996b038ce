"""Self-contact: gap gradient, Woodbury solve of the low-rank tangent, fold measure."""

import numpy as np
import pytest
import scipy.sparse as sp

from fem.physics.folds import fold_runs
from fem.physics.selfcontact import gap_gradient
from fem.solve.lowrank import CoupledModel, CoupledTangent


def test_fem_selfcontact_gap_gradient_matches_finite_differences():
    rng = np.random.default_rng(1)
    xs, x1, x2 = rng.normal(size=(3, 5, 2))
    g, xi, dg = gap_gradient(xs, x1, x2)
    eps = 1e-7
    for k in range(6):
        args = [xs.copy(), x1.copy(), x2.copy()]
        args[k // 2][:, k % 2] += eps
        gp = gap_gradient(*args)[0]
        args[k // 2][:, k % 2] -= 2 * eps
        gm = gap_gradient(*args)[0]
        np.testing.assert_allclose(dg[:, k], (gp - gm) / (2 * eps), rtol=1e-6, atol=1e-8)
    # flat segment along +x: outward normal +y, gap = height, projection parameter
    g, xi, _ = gap_gradient(np.array([[0.3, -0.1]]), np.array([[0.0, 0.0]]),
                            np.array([[1.0, 0.0]]))
    assert g[0] == pytest.approx(-0.1) and xi[0] == pytest.approx(0.3)


def test_fem_lowrank_woodbury_equals_direct_solve():
    rng = np.random.default_rng(2)
    n, p = 40, 3
    A = sp.diags([-1.0, 2.5, -1.0], [-1, 0, 1], shape=(n, n)).tocsr()
    V = sp.random(n, p, density=0.2, random_state=3, format="csc")
    k = rng.uniform(1, 10, p)
    b = rng.normal(size=n)
    model = CoupledModel.__new__(CoupledModel)
    model.solve_sparse = None

    from fem.solve.linsolve import LinearBackend

    class Lin(LinearBackend):

        def solve(self, K, rhs):
            return sp.linalg.spsolve(K.tocsc(), rhs)

    from fem.solve.solver import Timings
    model.linear, model.timings = Lin(), Timings()
    x = model.solve(CoupledTangent(A, V, k), b)
    full = (A + V @ sp.diags(k) @ V.T).toarray()
    np.testing.assert_allclose(full @ x, b, atol=1e-10)


def test_fem_fold_runs_half_contour_length():
    x = np.column_stack([np.arange(10) * 0.2, np.zeros(10)])
    runs = fold_runs(np.array([2, 3, 4, 5, 8]), x, gap=2)
    assert runs[0][:2] == (2, 5) and runs[0][2] == pytest.approx(0.3)
    assert runs[1][:2] == (8, 8) and runs[1][2] == 0.0
    assert fold_runs(np.array([], dtype=int), x) == []


def test_fem_selfcontact_closest_gap_is_continuous_across_a_vertex():
    """A slave sliding past the end of a segment: the gap switches from the line gap to
    the distance to the end vertex without a jump, and its gradient matches differences."""
    from fem.physics.selfcontact import SelfContact, closest_gap

    poly = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, -0.6]])  # convex vertex at (1, 0)
    nn = SelfContact.node_normals(poly)
    xs_path = np.stack([np.linspace(0.6, 1.4, 801), np.full(801, -0.02)], 1)
    g0, xi0, _ = closest_gap(xs_path, np.repeat(poly[[0]], 801, 0),
                             np.repeat(poly[[1]], 801, 0), nn, np.zeros(801, int))
    g1, xi1, _ = closest_gap(xs_path, np.repeat(poly[[1]], 801, 0),
                             np.repeat(poly[[2]], 801, 0), nn, np.ones(801, int))
    closest = np.where(np.abs(g0) < np.abs(g1), g0, g1)
    assert np.abs(np.diff(closest)).max() < 2e-3  # steps of the path are 1e-3
    assert (xi0 > 1).any() and (xi1 < 0).any()  # both segment ends were crossed
    rng = np.random.default_rng(3)
    for xs in ([1.2, -0.05], [0.5, -0.05], [-0.3, 0.1]):
        z = np.concatenate([xs, poly[0], poly[1]]) + 0.0
        g, _, dg = closest_gap(z[None, 0:2], z[None, 2:4], z[None, 4:6], nn, np.zeros(1, int))
        d = rng.normal(size=6) * 1e-6
        gp = closest_gap((z + d)[None, 0:2], (z + d)[None, 2:4], (z + d)[None, 4:6], nn,
                         np.zeros(1, int))[0]
        gm = closest_gap((z - d)[None, 0:2], (z - d)[None, 2:4], (z - d)[None, 4:6], nn,
                         np.zeros(1, int))[0]
        assert (gp - gm)[0] / 2 == pytest.approx(dg[0] @ d, rel=1e-5, abs=1e-14)


def test_fem_fold_spans_enclosed_stretch():
    from fem.physics.folds import fold_spans

    x = np.stack([np.arange(12.0), np.zeros(12)], 1)
    # a closed fold 3..8 (pairs 3->7 and 5->4) and a separate one 10..11
    spans = fold_spans(np.array([3, 5, 10]), np.array([7, 4, 10]), x)
    assert [(a, b) for a, b, _ in spans] == [(3, 8), (10, 11)]
    assert spans[0][2] == pytest.approx(2.5) and spans[1][2] == pytest.approx(0.5)
    # losing the inner pair keeps the fold's size: it is still enclosed by 3 -> 7
    assert fold_spans(np.array([3]), np.array([7]), x)[0][2] == pytest.approx(2.5)
    assert fold_spans(np.array([], int), np.array([], int), x) == []


def _slit_contact():
    """Self-contact item on a tiny mesh whose surface holds a closed one-element slit
    (positions from the 5.5 kPa fold at h = 0.25 um where Newton 2-cycled): the tip at
    node 5, its mouth nodes 4 and 6 pressed together 1.6 nm apart."""
    from fem.core.mesh import substrate_mesh
    from fem.physics.selfcontact import SelfContact

    h = 0.25e-6
    mesh = substrate_mesh(10 * h, 2 * h, h, (-5 * h, 5 * h), 2 * h)
    sc = SelfContact(mesh, penalty=100 * 1.89e3 / h)
    slit = np.array([[10.9057, -2.2954], [11.1450, -2.1574], [11.3547, -2.0327],
                     [11.1966, -2.4854], [11.3531, -2.0317], [11.4856, -2.0436],
                     [11.6997, -1.7940]]) * 1e-6
    slit += sc.X[2] - slit[0] - [0.0, 2.2954e-6]  # nodes 2..8, the rest flat at y = 0
    u = np.zeros(mesh.n_dofs)
    u[sc.dofs[2:9]] = slit - sc.X[2:9]
    # the history filter as in the run: the slit is the last converged state and no pair
    # was active before (the mouth pairs, 2 nm deep, pass; a node behind its neighbour
    # face, 0.16 um deep, does not)
    sc._x_conv = sc.positions(u)
    return sc, u


def _dense_tangent(sc, u):
    lr = sc.evaluate(u).lowrank
    K = np.zeros((sc.n_dofs, sc.n_dofs))
    for d, v, k in zip(lr.dofs, lr.values, lr.k, strict=True):
        K[np.ix_(d, d)] += k * np.outer(v, v)
    return K


def test_fem_selfcontact_tangent_of_a_slave_pressed_onto_a_vertex():
    """At the slit's mouth one slave's closest feature is the other face's end vertex:
    the energy k/2 |x_s - x_v|^2 has the full Hessian k I there. The tangent must match
    differences of the residual (with only k grad g grad g^T it misses half of it)."""
    sc, u = _slit_contact()
    s, m, g, xi, dg, branch = sc.active_pairs(u)
    assert (branch > 0).any() and len(s) >= 2
    K = _dense_tangent(sc, u)
    rng = np.random.default_rng(4)
    for _ in range(3):
        d = np.zeros(sc.n_dofs)
        d[sc.dofs[2:9]] = rng.normal(size=(7, 2)) * 1e-13
        fd = (sc.evaluate(u + d, matrix=False).vector
              - sc.evaluate(u - d, matrix=False).vector) / 2
        np.testing.assert_allclose(K @ d, fd, atol=2e-2 * np.abs(fd).max())
    # moving the vertex pair's slave across its gap direction: the gradient-only
    # tangent has no stiffness there, the residual has k (the test can fail)
    j = np.nonzero(branch > 0)[0][0]
    e = dg[j, 0:2]
    d = np.zeros(sc.n_dofs)
    d[sc.dofs[s[j]]] = np.array([-e[1], e[0]]) * 1e-13
    fd = (sc.evaluate(u + d, matrix=False).vector - sc.evaluate(u - d, matrix=False).vector) / 2
    K1 = np.zeros_like(K)  # k grad g grad g^T only
    for a, b, v in zip(s, m, dg, strict=True):
        dd = sc.dofs[[a, b, b + 1]].ravel()
        K1[np.ix_(dd, dd)] += sc.k[a] * np.outer(v, v)
    np.testing.assert_allclose(K @ d, fd, atol=2e-2 * np.abs(fd).max())
    assert np.abs(K1 @ d - fd).max() > 0.9 * np.abs(fd).max()


def test_fem_selfcontact_frozen_selection_is_smooth():
    """Frozen, a slave keeps its segment and closest feature: moving the mouth node
    along the face past the segment's end changes the energy smoothly, and the
    selection returns at the commit."""
    sc, u = _slit_contact()
    s0, m0, *_ , b0 = sc.active_pairs(u)
    sc.freeze(u)
    s1, m1, *_ , b1 = sc.active_pairs(u)
    assert np.array_equal(np.sort(s0), np.sort(s1))
    # slide the mouth node 6 (surface index) by +-3 nm along x: energy stays smooth
    shifts = np.linspace(-3e-9, 3e-9, 61)
    e = []
    for dx in shifts:
        v = u.copy()
        v[sc.dofs[6, 0]] += dx
        e.append(sc.evaluate(v, matrix=False).energy)
    second = np.abs(np.diff(e, 2))
    assert second.max() < 10 * np.median(second) + 1e-30
    sc.commit(u)
    assert sc._frozen is None


def test_fem_selfcontact_gap_hessian_matches_finite_differences():
    """Second derivatives of the line gap and of a vertex gap (both signs) against
    central differences of the gradient."""
    from fem.physics.selfcontact import SelfContact, closest_features, closest_gap, gap_hessian

    rng = np.random.default_rng(5)
    poly = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, -0.6]])
    nn = SelfContact.node_normals(poly)
    m = np.zeros(1, int)
    seen = set()
    for xs in ([0.4, -0.1], [1.3, -0.05], [-0.3, 0.1], [0.7, 0.3], [1.2, 0.2]):
        z = np.concatenate([xs, poly[0], poly[1]]) + rng.normal(size=6) * 0.01
        b, sg = closest_features(z[None, 0:2], z[None, 2:4], z[None, 4:6], nn, m)
        seen.add((int(b[0]), float(sg[0])))
        H = gap_hessian(z[None, 0:2], z[None, 2:4], z[None, 4:6], b, sg)[0]
        fd = np.zeros((6, 6))
        for k in range(6):
            e = np.zeros(6)
            e[k] = 1e-6
            gp = closest_gap((z + e)[None, 0:2], (z + e)[None, 2:4], (z + e)[None, 4:6],
                             nn, m, b, sg)[2][0]
            gm = closest_gap((z - e)[None, 0:2], (z - e)[None, 2:4], (z - e)[None, 4:6],
                             nn, m, b, sg)[2][0]
            fd[:, k] = (gp - gm) / 2e-6
        np.testing.assert_allclose(H, fd, atol=1e-8 * np.abs(fd).max())
        np.testing.assert_allclose(H, H.T, atol=1e-12)
    assert {b for b, _ in seen} == {0, 1, 2}  # interior and both vertex branches


def test_fem_selfcontact_slit_faces_keep_the_line_gap_past_the_tip():
    """The edge 1-2 of a one-element slit (tip node 1) swinging across the line of the
    other face 0-1 (segment 0 = slave - 2) past the tip: the gap is the face's line gap,
    so it passes zero continuously where the faces cross; the distance to the tip would
    stay at the edge length (1) and the crossing would show only once the projection
    falls back onto the face, 0.9 h deep at once."""
    from fem.physics.selfcontact import SelfContact, closest_gap

    tip = np.array([0.0, -1.0])
    face = np.array([[-0.2, 0.0], [0.0, -1.0]])  # node 0 (mouth) -> node 1 (tip)
    ang = np.linspace(np.deg2rad(-60), np.deg2rad(-100), 401)  # edge 1 -> 2; face at -78.7
    slave_x = tip + np.stack([np.cos(ang), np.sin(ang)], 1)
    n = len(ang)
    x1, x2 = np.repeat(face[[0]], n, 0), np.repeat(face[[1]], n, 0)
    nn = SelfContact.node_normals(np.vstack([face, slave_x[:1]]))
    m, s = np.zeros(n, int), np.full(n, 2)
    g, xi, _ = closest_gap(slave_x, x1, x2, nn, m, slave=s)
    assert (xi > 1).all()  # the slave is always past the tip's end of the face
    assert g[0] > 0 > g[-1]  # it crosses the face's line
    assert np.abs(np.diff(g)).max() < 2 * np.abs(np.diff(ang)).max()  # continuous
    gv, _, _ = closest_gap(slave_x, x1, x2, nn, m)  # without the slave: vertex distance
    assert np.allclose(np.abs(gv), 1.0)
