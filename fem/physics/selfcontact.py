"""Self-contact item: frictionless node-to-segment penalty contact of the top surface.

The surface is the polyline of the top nodes inside the fine band (left to right; the
outward normal of segment ``(x_1, x_2)`` is ``(-a_y, a_x)/|a|``, ``a = x_2 - x_1``).
Every node is a slave against every segment that does not contain it (two passes), with
the signed distance ``g`` to the segment's closest point (the line gap
``a x (x_s - x_1) / |a|`` when the projection ``xi`` lies in [0, 1], else the distance to
the end vertex signed by the vertex normal: continuous when the closest point moves to
the next segment, where a projection-only gap jumps by up to a tenth of an element and
stalls Newton in a fold snap); the energy is
``k/2 <-g>^2`` with ``k = eps_s A_s`` (``A_s`` the slave's reference tributary length).

Spurious contact at convex corners (``fem.md`` section 9, pitfall 3) is excluded: the
slave must face the segment (one of the slave's two segments has a normal opposing the
master's, ``n . n_m < -0.25``; at a convex corner or the kink of the adhesive contact edge
the normals are nearly parallel), the penetration must
be below one element, and the slave must have been outside the segment
(``g > -0.02 h``: a penalty penetration is ~h/100, while the node behind a convex corner
sits 0.1-0.9 h behind the neighbouring segment's line) in the last converged state, or
in contact then with that segment or a neighbouring one (sliding across a vertex).
Each slave keeps its closest eligible segment.

The tangent ``k grad g grad g^T`` of a pair couples distant surface DOFs, which would
destroy the band of the solid's tangent; it is returned as a low-rank term
(:class:`LowRank`) that :class:`fem.solve.lowrank.CoupledModel` adds by the Woodbury identity.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from fem.core.items import Evaluation, Item, LowRank

__all__ = ["LowRank", "SelfContact", "closest_features", "closest_gap", "gap_gradient",
           "gap_hessian"]


def gap_gradient(xs, x1, x2):
    """Signed gap of slave points to segment lines and its gradient (pure, vectorised).

    Returns ``g`` (p,), ``xi`` (p,) and ``dg`` (p, 6) with respect to
    ``(xs, x1, x2)`` flattened.
    """
    a = x2 - x1
    d = xs - x1
    L2 = (a * a).sum(1)
    L = np.sqrt(L2)
    c = a[:, 0] * d[:, 1] - a[:, 1] * d[:, 0]
    g = c / L
    xi = (a * d).sum(1) / L2
    dc_s = np.stack([-a[:, 1], a[:, 0]], 1)
    dc_2 = np.stack([d[:, 1], -d[:, 0]], 1)
    dc_1 = -dc_s - dc_2
    dL_2 = a / L[:, None]
    dg = np.concatenate([dc_s / L[:, None], dc_1 / L[:, None] + (c / L2)[:, None] * dL_2,
                         dc_2 / L[:, None] - (c / L2)[:, None] * dL_2], axis=1)
    return g, xi, dg


def _to_vertex(xs, x1, x2, branch):
    """Slaves whose closest feature is a vertex: mask ``out``, ``end`` (the segment's end
    vertex, else its start), offsets ``d = xs - v`` and distances ``|d|`` of those."""
    out = branch > 0
    end = branch[out] == 2
    d = xs[out] - np.where(end[:, None], x2[out], x1[out])
    return out, end, d, np.maximum(np.hypot(*d.T), 1e-300)


def closest_gap(xs, x1, x2, node_normals, m, branch=None, sign=None, slave=None):
    """Signed distance of slave points to the closest point of segments (pure).

    Inside the segment (``0 <= xi <= 1``) it is the line gap of :func:`gap_gradient`;
    beyond an end it is the distance to that end vertex, signed by the vertex normal
    (``node_normals[m]`` or ``node_normals[m + 1]``). Returns ``g``, ``xi``, ``dg``
    (p, 6) as :func:`gap_gradient` (the vertex normal's own variation is left out).
    ``branch`` (p,) (0 line, 1 start vertex, 2 end vertex) and ``sign`` (p,) fix the
    closest feature and the vertex gap's sign instead (a frozen contact set, see
    :meth:`SelfContact.freeze`); :func:`closest_features` returns them (``slave``: the
    slaves' surface indices, see there).
    """
    g, xi, dg = gap_gradient(xs, x1, x2)
    if branch is None:
        branch, sign = closest_features(xs, x1, x2, node_normals, m, xi, slave)
    out, end, d, dist = _to_vertex(xs, x1, x2, branch)
    if out.any():
        sgn = sign[out]
        e = (sgn / dist)[:, None] * d
        dgo = np.zeros((len(d), 6))
        dgo[:, 0:2] = e
        dgo[~end, 2:4] = -e[~end]
        dgo[end, 4:6] = -e[end]
        g = g.copy()
        g[out] = sgn * dist
        dg = dg.copy()
        dg[out] = dgo
    return g, xi, dg


def closest_features(xs, x1, x2, node_normals, m, xi=None, slave=None):
    """Closest feature of each segment to its slave point and the sign of a vertex gap.

    Returns ``branch`` (p,) int (0 the segment's interior, 1 its start vertex, 2 its end
    vertex) and ``sign`` (p,) (+1 outside by the vertex normal, -1 behind it; 1 for the
    interior).

    With the slaves' surface indices ``slave``, a segment that shares a vertex with the
    slave's own edge (``m = slave - 2`` or ``m = slave + 1``: the faces of a one-element
    slit) keeps the line gap past that shared vertex: the distance to it is just the
    slave's edge length, always positive, so a slave swinging round the slit's tip
    into the other face was not seen until it lay 0.9 h behind that face's line, where
    the line gap switched on at once (measured: 5.5 kPa, h = 0.2 um, +3e-9 J/m).
    """
    if xi is None:
        _, xi, _ = gap_gradient(xs, x1, x2)
    start, end = xi < 0, xi > 1
    if slave is not None:
        start &= m != slave + 1
        end &= m != slave - 2
    branch = np.where(start, 1, np.where(end, 2, 0))
    sign = np.ones(len(xi))
    out = branch > 0
    if out.any():
        end = branch[out] == 2
        v = np.where(end[:, None], x2[out], x1[out])
        nv = node_normals[np.where(end, m[out] + 1, m[out])]
        sign[out] = np.where(((xs[out] - v) * nv).sum(1) >= 0, 1.0, -1.0)
    return branch, sign


_J = np.array([[0.0, 1.0], [-1.0, 0.0]])  # a x d = a^T J d


def gap_hessian(xs, x1, x2, branch, sign):
    """Second derivatives of :func:`closest_gap` (p, 6, 6) w.r.t. ``(xs, x1, x2)``.

    Line gap ``g = c / L`` with ``c = a x d`` (``a = x2 - x1``, ``d = xs - x1``,
    ``L = |a|``): ``g'' = c''/L - (c' L'^T + L' c'^T)/L^2 - c L''/L^2 + 2 c L' L'^T/L^3``
    (``c''`` constant, ``L'' = (I - a a^T/L^2)/L`` on the segment's nodes). Vertex gap
    ``g = sign |xs - v|``: ``sign (I - e e^T)/|xs - v|`` on ``(xs, v)``.
    """
    p = len(xs)
    H = np.zeros((p, 6, 6))
    a, d = x2 - x1, xs - x1
    L = np.maximum(np.hypot(*a.T), 1e-300)
    c = a[:, 0] * d[:, 1] - a[:, 1] * d[:, 0]
    ah = a / L[:, None]
    dc = np.concatenate([a @ _J, d @ _J.T, -(a @ _J) - d @ _J.T], 1)  # order xs, x2, x1
    dc = dc[:, [0, 1, 4, 5, 2, 3]]  # -> xs, x1, x2
    dL = np.concatenate([np.zeros((p, 2)), -ah, ah], 1)
    C = np.zeros((6, 6))
    C[0:2, 4:6], C[0:2, 2:4] = _J.T, -_J.T
    C[4:6, 0:2], C[4:6, 2:4] = _J, -_J
    C[2:4, 4:6], C[2:4, 0:2] = -_J.T, -_J
    P = np.eye(2) - ah[:, :, None] * ah[:, None, :]
    HL = np.zeros((p, 6, 6))
    HL[:, 2:4, 2:4] = HL[:, 4:6, 4:6] = P / L[:, None, None]
    HL[:, 2:4, 4:6] = HL[:, 4:6, 2:4] = -P / L[:, None, None]
    outer = dc[:, :, None] * dL[:, None, :]
    H[:] = (C[None] / L[:, None, None] - (outer + np.swapaxes(outer, 1, 2)) / (L**2)[:, None, None]
            - (c / L**2)[:, None, None] * HL
            + (2 * c / L**3)[:, None, None] * dL[:, :, None] * dL[:, None, :])
    out, end, e, dist = _to_vertex(xs, x1, x2, branch)
    if out.any():
        e = e / dist[:, None]
        Pv = (np.eye(2) - e[:, :, None] * e[:, None, :]) * (sign[out] / dist)[:, None, None]
        Hv = np.zeros((len(e), 6, 6))
        vs = np.where(end, 4, 2)
        idx = np.arange(len(e))
        Hv[:, 0:2, 0:2] = Pv
        for q in (2, 4):  # the vertex's block (the other segment node has none)
            sel = vs == q
            Hv[idx[sel], q:q + 2, q:q + 2] = Pv[sel]
            Hv[idx[sel], 0:2, q:q + 2] = -Pv[sel]
            Hv[idx[sel], q:q + 2, 0:2] = -Pv[sel]
        H[out] = Hv
    return H


class SelfContact(Item):
    """Node-to-segment self-contact of the top surface (see the module docstring).

    Parameters
    ----------
    mesh : Mesh
        Substrate mesh (its ``fine_x`` band selects the surface nodes).
    penalty : float
        ``eps_s`` in N/m^3.
    """

    def __init__(self, mesh, penalty: float):
        top = mesh.top
        X = mesh.points[top]
        lo, hi = mesh.info.get("fine_x", (-np.inf, np.inf))
        h = mesh.h_min
        keep = (X[:, 0] >= lo - 0.5 * h) & (X[:, 0] <= hi + 0.5 * h)
        self.nodes = top[keep]
        self.X = X[keep]
        self.A = mesh.top_tributary()[keep]
        self.k = penalty * self.A
        self.h = h
        self.dofs = np.stack([2 * self.nodes, 2 * self.nodes + 1], axis=1)
        self.n_dofs = mesh.n_dofs
        self.radius = 3.0 * h
        n = len(self.nodes)
        self._x_conv = self.X.copy()
        self._active_keys = np.zeros(0, dtype=np.int64)
        self._frozen = None  # (slave, segment, branch, sign) fixed by freeze()
        self.n = n

    # -- geometry ---------------------------------------------------------------------
    def positions(self, u: np.ndarray) -> np.ndarray:
        return self.X + u[self.dofs]

    @staticmethod
    def segment_normals(x: np.ndarray) -> np.ndarray:
        """Unit outward normals of the surface segments, (n - 1, 2)."""
        t = np.diff(x, axis=0)
        return np.stack([-t[:, 1], t[:, 0]], 1) / np.hypot(*t.T)[:, None]

    @staticmethod
    def node_normals(x: np.ndarray) -> np.ndarray:
        """Unit outward normals of the surface nodes (mean of the adjacent segments')."""
        t = np.diff(x, axis=0)
        ns = np.stack([-t[:, 1], t[:, 0]], 1) / np.hypot(*t.T)[:, None]
        nn = np.zeros_like(x)
        nn[:-1] += ns
        nn[1:] += ns
        return nn / np.maximum(np.hypot(*nn.T), 1e-300)[:, None]

    def _candidates(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(slave, segment) candidate pairs near each other."""
        pairs = cKDTree(x).query_pairs(self.radius, output_type="ndarray")
        if len(pairs) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        i, j = pairs[:, 0], pairs[:, 1]
        s = np.concatenate([i, i, j, j])
        m = np.concatenate([j - 1, j, i - 1, i])
        ok = (m >= 0) & (m < self.n - 1) & (m != s) & (m != s - 1)
        key = np.unique(s[ok] * self.n + m[ok])
        return key // self.n, key % self.n

    def active_pairs(self, u: np.ndarray):
        """Active (slave, segment, g, xi, dg) of state ``u``.

        The gap is the signed distance to the closest point of the segment (its end
        vertex when the projection falls outside, signed by the vertex normal), so it
        is continuous when a slave's closest point moves from one segment to the next;
        each slave keeps its closest eligible segment. While frozen (:meth:`freeze`)
        the slaves of the frozen selection keep its segment and closest feature.
        """
        s, m, g, xi, dg, branch = self._selection(u)
        act = (g < 0) & (g > -self.h)
        return s[act], m[act], g[act], xi[act], dg[act], branch[act]

    def _selection(self, u: np.ndarray):
        """Every slave's closest eligible segment (active or not): slave, segment, gap,
        projection, gap gradient and closest feature (see :func:`closest_features`)."""
        x = self.positions(u)
        nn = self.node_normals(x)
        s, m = self._candidates(x)
        g, xi, dg = closest_gap(x[s], x[m], x[m + 1], nn, m, slave=s)
        gc, _, _ = closest_gap(self._x_conv[s], self._x_conv[m], self._x_conv[m + 1],
                               self.node_normals(self._x_conv), m, slave=s)
        key = s * self.n + m
        # came from outside (a penalty penetration of ~h/100 is still "outside"), or was
        # in contact with this segment or a neighbour (a slave sliding across a vertex)
        was = (np.isin(key, self._active_keys) | np.isin(key - 1, self._active_keys)
               | np.isin(key + 1, self._active_keys))
        allowed = (gc > -0.02 * self.h) | was
        ns = self.segment_normals(x)
        # facing if either segment next to the slave opposes the master segment
        left, right = ns[np.maximum(s - 1, 0)], ns[np.minimum(s, self.n - 2)]
        dot = np.minimum((left * ns[m]).sum(1), (right * ns[m]).sum(1))
        ok = allowed & (dot < -0.25)
        s, m, g, xi, dg = s[ok], m[ok], g[ok], xi[ok], dg[ok]
        if len(s):  # one segment per slave: the closest
            order = np.lexsort((np.abs(g), s))
            first = np.concatenate([[True], np.diff(s[order]) != 0])
            sel = order[first]
            s, m, g, xi, dg = s[sel], m[sel], g[sel], xi[sel], dg[sel]
        branch, _ = closest_features(x[s], x[m], x[m + 1], nn, m, xi, s)
        if self._frozen is not None:
            fs, fm, fb, fsign = self._frozen
            keep = ~np.isin(s, fs)
            fg, fxi, fdg = closest_gap(x[fs], x[fm], x[fm + 1], nn, fm, fb, fsign)
            s, m = np.concatenate([s[keep], fs]), np.concatenate([m[keep], fm])
            g, xi = np.concatenate([g[keep], fg]), np.concatenate([xi[keep], fxi])
            dg = np.concatenate([dg[keep], fdg])
            branch = np.concatenate([branch[keep], fb])
        return s, m, g, xi, dg, branch

    def freeze(self, u: np.ndarray) -> None:
        """Fix each slave's segment and closest feature (interior or which vertex, and
        the vertex gap's sign) as selected at ``u`` until the next commit or revert.

        The selection (eligibility, facing, closest segment, projection branch) is
        discontinuous where a collapsed surface edge or a crease tip makes it switch;
        a Newton iteration that lands on both sides in turn 2-cycles (measured: the
        5.5 kPa fold at h = 0.25 um, residual 2.4e-4 <-> 6.7e-4 N/m from one pair of a
        slave 2 nm behind a face). With the selection fixed the energy is continuously
        differentiable again (the penalty ``<-g>^2`` still opens and closes pairs);
        the solver calls this after ``SolverOptions.freeze_after`` iterations.
        """
        self._frozen = None
        s, m, *_ = self._selection(u)
        x = self.positions(u)
        b, sign = closest_features(x[s], x[m], x[m + 1], self.node_normals(x), m, slave=s)
        self._frozen = (s, m, b, sign)

    # -- item interface -------------------------------------------------------------
    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """No fixed-pattern values: the whole tangent is a low-rank term."""
        e = np.zeros(0, dtype=np.int64)
        return e, e

    def revert(self) -> None:
        """Discard a frozen selection (history changes only in :meth:`commit`)."""
        self._frozen = None

    def commit(self, u: np.ndarray) -> None:
        s, m, *_ = self.active_pairs(u)
        self._active_keys = np.sort(s * self.n + m)
        self._x_conv = self.positions(u)
        self._frozen = None

    def evaluate(self, u: np.ndarray, matrix: bool = True) -> Evaluation:
        """Penalty energy, nodal forces and the low-rank tangent.

        The tangent of a pair is ``k (grad g grad g^T + g grad^2 g)``
        (:func:`gap_hessian`), returned as the pair's eigenvectors (eigenvalues below
        1e-9 of the largest dropped; the curvature part may be slightly negative, the
        exact tangent converged quadratically where the positive part alone converged
        linearly). The curvature
        part is essential: inside a closed fold the faces slide along each other,
        where ``grad g`` is small and ``g grad^2 g`` up to 45 times larger (measured at
        the 5.5 kPa fold, h = 0.25 um; with ``k grad g grad g^T`` alone the tangent
        was off by half and Newton stalled); a slave pressed onto a vertex has the
        full ``k I`` (``k |x_s - x_v|^2 / 2``).
        """
        s, m, g, xi, dg, branch = self.active_pairs(u)
        vector = np.zeros(self.n_dofs)
        k = self.k[s]
        energy = float(0.5 * (k * g**2).sum())
        nodes3 = np.stack([s, m, m + 1], axis=1)
        dofs = self.dofs[nodes3].reshape(-1, 6)
        np.add.at(vector, dofs.ravel(), ((k * g)[:, None] * dg).ravel())
        ev = Evaluation(energy, vector, np.zeros(0) if matrix else None)
        if matrix:
            x = self.positions(u)
            sign = np.where(g < 0, -1.0, 1.0)
            H = gap_hessian(x[s], x[m], x[m + 1], branch, sign)
            H = k[:, None, None] * (dg[:, :, None] * dg[:, None, :] + g[:, None, None] * H)
            w, V = np.linalg.eigh(H) if len(s) else (np.zeros((0, 6)), np.zeros((0, 6, 6)))
            big = np.maximum(np.abs(w).max(axis=1, initial=0.0), 1e-300)
            keep = np.abs(w) > 1e-9 * big[:, None]
            pair, col = np.nonzero(keep)
            ev.lowrank = LowRank(dofs[pair], V[pair, :, col], w[pair, col])
        return ev

    # -- results ---------------------------------------------------------------------
    def contact_nodes(self, u: np.ndarray) -> np.ndarray:
        """Surface indices (into :attr:`nodes`) of slaves and masters in self-contact."""
        s, m, *_ = self.active_pairs(u)
        return np.unique(np.concatenate([s, m, m + 1])) if len(s) else s
