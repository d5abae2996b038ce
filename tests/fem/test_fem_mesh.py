"""Graded structured substrate mesh."""

import numpy as np
import pytest

from fem.core.mesh import graded_axis, substrate_mesh


def test_fem_mesh_graded_band_is_square_and_smooth():
    h = 0.2e-6
    m = substrate_mesh(200e-6, 50e-6, h, (-12e-6, 32e-6), 4.4e-6, growth=1.15, h_max=4e-6)
    dx, dy = np.diff(m.xs), np.diff(m.ys)
    assert m.xs[0] == pytest.approx(-100e-6) and m.xs[-1] == pytest.approx(100e-6)
    assert m.ys[0] == pytest.approx(-50e-6) and m.ys[-1] == 0.0
    band = (m.xs[:-1] >= -12e-6 - h) & (m.xs[1:] <= 32e-6 + h)
    np.testing.assert_allclose(dx[band], h, rtol=1e-6)
    assert band.sum() == pytest.approx(44e-6 / h, abs=1)
    np.testing.assert_allclose(dy[-22:], h, rtol=1e-6)  # top 4.4 um
    # neighbour ratios bounded by the growth factor, sizes capped
    for d in (dx, dy):
        ratio = d[1:] / d[:-1]
        assert np.all(np.maximum(ratio, 1 / ratio) <= 1.15 * 1.001)
        assert d.max() <= 4e-6 * 1.0001
    assert m.n_cells == (m.nx - 1) * (m.ny - 1)
    assert m.n_dofs == 2 * m.nx * m.ny
    assert m.h_min == pytest.approx(h)
    # counter-clockwise cells
    p = m.points[m.cells]
    area = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 3, 1] - p[:, 0, 1])
                  - (p[:, 3, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1]))
    assert np.all(area > 0)
    assert area.sum() == pytest.approx(200e-6 * 50e-6, rel=1e-9)
    assert "DOFs" in m.describe()


def test_fem_mesh_tributary_lengths_sum_to_width():
    m = substrate_mesh(10.0, 3.0, 0.25, (-1.0, 2.0), 1.0, growth=1.2, h_max=1.0)
    assert m.top_tributary().sum() == pytest.approx(10.0)
    assert np.all(np.diff(m.points[m.top, 0]) > 0)


def test_fem_graded_axis_band_at_boundary():
    x = graded_axis(-5.0, 0.0, -1.0, 0.0, 0.1, 1.2, 1.0)
    np.testing.assert_allclose(np.diff(x)[-10:], 0.1)
    assert x[-1] == 0.0 and x[0] == -5.0


def test_fem_graded_axis_band_reaching_the_end_by_round_off():
    """A 30 um slide on an 80 um substrate at h = 1 um: the band's end falls on the
    domain's end up to 7e-21 m; that sliver must not become a degenerate element (it
    made ``quad_geometry`` refuse the mesh)."""
    half = np.sqrt(3.4e-6 * (17e-6 - 3.4e-6))  # the scene's contact half-width
    x = graded_axis(-40e-6, 40e-6, -half - 3e-6, 30e-6 + half + 3e-6, 1e-6, 1.25, 3e-6)
    assert x[-1] == 40e-6 and np.diff(x).min() > 0.99e-6


def test_fem_scene_mesh_shift_moves_the_fine_band_grid_lines():
    """``[mesh] shift`` moves the band's grid lines along x by exactly that much (a
    sub-element shift for a mesh-sensitivity ensemble); the band keeps its elements."""
    from pathlib import Path

    from fem.problem.scene import load_scene, make_mesh

    scene = load_scene(Path(__file__).parents[2] / "fem" / "scenes" / "paper_fig5_sigma5p5.toml")
    scene = scene.updated({"mesh": {"surface_element": 1e-6}})
    base = make_mesh(scene)
    moved = make_mesh(scene.updated({"mesh": {"shift": 0.25e-6}}))
    h = 1e-6
    inside = lambda m: m.xs[(m.xs > -5e-6) & (m.xs < 20e-6)]  # noqa: E731
    a, b = inside(base), inside(moved)
    np.testing.assert_allclose(np.diff(a), h, rtol=1e-9)
    np.testing.assert_allclose(np.diff(b), h, rtol=1e-9)
    # every band line moved by the shift (mod h: the window may gain or lose a line)
    offset = np.mod(b[:, None] - a[None, :], h)
    assert np.min(np.abs(offset - 0.25e-6), axis=1).max() < 1e-12
    assert moved.nx == base.nx and moved.xs[0] == base.xs[0] and moved.xs[-1] == base.xs[-1]
