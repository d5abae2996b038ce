"""Meshes shared by the fem element tests (imported by name: pytest puts this folder on the
path of the test modules beside it)."""

from __future__ import annotations

import numpy as np

from fem.core.mesh import Mesh, substrate_mesh


def distorted_mesh() -> Mesh:
    """A small graded substrate mesh (4 x 2, unit lengths) whose inner nodes are moved at
    random by up to 0.08 (seeded): non-affine elements for patch and kernel tests."""
    m = substrate_mesh(4.0, 2.0, 0.5, (-1.0, 1.0), 1.0, growth=1.3, h_max=1.0)
    rng = np.random.default_rng(3)
    pts = m.points.copy()
    inner = (np.abs(pts[:, 0]) < 1.999) & (pts[:, 1] < -1e-9) & (pts[:, 1] > -1.999)
    pts[inner] += 0.08 * rng.uniform(-1, 1, (inner.sum(), 2))
    return Mesh(pts, m.cells, m.xs, m.ys)
