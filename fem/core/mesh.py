"""Graded structured quadrilateral meshes of the substrate.

The substrate occupies ``x in [-W/2, W/2]``, ``y in [-H, 0]`` (top surface at
``y = 0``). A tensor-product grid is square (edge ``h``) inside a fine band
``x in [x_lo, x_hi]``, ``y in [-d_fine, 0]`` and grows geometrically (factor
``growth``, capped at ``h_max``) with depth and away from the band.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Mesh", "graded_axis", "substrate_mesh"]


@dataclass(frozen=True)
class Mesh:
    """A structured quad mesh (immutable).

    Attributes
    ----------
    points : (n_nodes, 2) ndarray
        Reference coordinates in m.
    cells : (n_cells, 4) ndarray of int
        Node indices, counter-clockwise.
    xs, ys : ndarray
        Grid lines in x (left to right) and y (bottom to top), in m.
    """

    points: np.ndarray
    cells: np.ndarray
    xs: np.ndarray
    ys: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def nx(self) -> int:
        """Number of nodes along x."""
        return len(self.xs)

    @property
    def ny(self) -> int:
        """Number of nodes along y."""
        return len(self.ys)

    @property
    def n_nodes(self) -> int:
        return len(self.points)

    @property
    def n_cells(self) -> int:
        return len(self.cells)

    @property
    def n_dofs(self) -> int:
        """Displacement degrees of freedom (2 per node)."""
        return 2 * len(self.points)

    def node(self, i: np.ndarray | int, j: np.ndarray | int) -> np.ndarray:
        """Node index of grid column ``i`` (x) and row ``j`` (y, 0 = bottom)."""
        return np.asarray(j) * self.nx + np.asarray(i)

    @property
    def top(self) -> np.ndarray:
        """Top-surface nodes, ordered left to right."""
        return self.node(np.arange(self.nx), self.ny - 1)

    @property
    def bottom(self) -> np.ndarray:
        """Bottom nodes, left to right."""
        return self.node(np.arange(self.nx), 0)

    @property
    def left(self) -> np.ndarray:
        """Left-side nodes, bottom to top."""
        return self.node(0, np.arange(self.ny))

    @property
    def right(self) -> np.ndarray:
        """Right-side nodes, bottom to top."""
        return self.node(self.nx - 1, np.arange(self.ny))

    @property
    def h_min(self) -> float:
        """Smallest element edge in m."""
        return float(min(np.diff(self.xs).min(), np.diff(self.ys).min()))

    def top_tributary(self) -> np.ndarray:
        """Reference tributary length of each top node (half the adjacent edges), in m."""
        dx = np.diff(self.xs)
        length = np.zeros(self.nx)
        length[:-1] += dx / 2
        length[1:] += dx / 2
        return length

    def describe(self) -> str:
        """One-line summary: element and DOF counts and sizes."""
        return (
            f"{self.n_cells} elements ({self.nx - 1} x {self.ny - 1}), {self.n_nodes} nodes, "
            f"{self.n_dofs} DOFs, h_min {self.h_min * 1e6:.3g} um, "
            f"h_max {max(np.diff(self.xs).max(), np.diff(self.ys).max()) * 1e6:.3g} um"
        )


def _grow(length: float, h: float, growth: float, h_max: float) -> np.ndarray:
    """Element sizes ``min(h q^k, h_max)``, k = 1..n, that exactly fill ``length``.

    ``n`` is the smallest count with ratio ``growth`` that reaches ``length``; the ratio
    ``q <= growth`` is then found by bisection, so neighbour ratios never exceed ``growth``.
    """
    if length <= 1e-9 * h:  # a band ending at the domain's end up to round-off
        return np.zeros(0)

    def sizes(q: float, n: int) -> np.ndarray:
        return np.minimum(h * q ** np.arange(1, n + 1), h_max)

    n = 1
    while sizes(growth, n).sum() < length:
        n += 1
    if sizes(1.0, n).sum() >= length:  # short gap: uniform elements
        n = max(1, int(round(length / h)))
        return np.full(n, length / n)
    lo, hi = 1.0, growth
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if sizes(mid, n).sum() < length else (lo, mid)
    out = sizes(hi, n)
    return out * (length / out.sum())


def graded_axis(
    lo: float, hi: float, fine_lo: float, fine_hi: float, h: float, growth: float, h_max: float
) -> np.ndarray:
    """Grid lines on ``[lo, hi]``: uniform ``h`` on ``[fine_lo, fine_hi]``, graded outside.

    Parameters
    ----------
    lo, hi : float
        Ends of the axis in m.
    fine_lo, fine_hi : float
        The uniform band (clipped to ``[lo, hi]``); its length is rounded to whole elements.
    h : float
        Element size in the band in m.
    growth : float
        Ratio of neighbouring element sizes outside the band (> 1).
    h_max : float
        Largest element size in m.

    Returns
    -------
    ndarray
        Increasing coordinates from ``lo`` to ``hi``.
    """
    fine_lo, fine_hi = max(lo, fine_lo), min(hi, fine_hi)
    n = max(1, int(round((fine_hi - fine_lo) / h)))
    if fine_hi >= hi and fine_lo <= lo:
        n, fine_lo, fine_hi = max(1, int(round((hi - lo) / h))), lo, hi
    elif fine_hi >= hi:  # band anchored at the upper end (e.g. the surface)
        fine_lo = max(lo, hi - n * h)
        fine_hi = hi
    elif fine_lo <= lo:
        fine_hi = min(hi, lo + n * h)
    else:
        centre = 0.5 * (fine_lo + fine_hi)
        fine_lo, fine_hi = max(lo, centre - n * h / 2), min(hi, centre + n * h / 2)
    band = np.linspace(fine_lo, fine_hi, n + 1)
    left = fine_lo - np.cumsum(_grow(fine_lo - lo, h, growth, h_max))[::-1]
    right = fine_hi + np.cumsum(_grow(hi - fine_hi, h, growth, h_max))
    x = np.concatenate([left, band, right])
    x[0], x[-1] = lo, hi
    return x


def substrate_mesh(
    width: float,
    thickness: float,
    h: float,
    fine_x: tuple[float, float],
    fine_depth: float,
    growth: float = 1.15,
    h_max: float | None = None,
) -> Mesh:
    """Graded structured quad mesh of the rectangular substrate.

    Parameters
    ----------
    width, thickness : float
        Substrate size in m; ``x`` spans ``[-width/2, width/2]``, ``y`` spans ``[-thickness, 0]``.
    h : float
        Square element edge in the fine band (the surface element size) in m.
    fine_x : (float, float)
        x-range of the fine band in m (where the probe reaches and sweeps).
    fine_depth : float
        Depth of the fine band below the surface in m.
    growth : float, optional
        Size ratio of neighbouring elements outside the band.
    h_max : float, optional
        Largest element edge in m (default ``thickness / 10``).

    Returns
    -------
    Mesh
    """
    if h_max is None:
        h_max = thickness / 10
    xs = graded_axis(-width / 2, width / 2, fine_x[0], fine_x[1], h, growth, h_max)
    ys = graded_axis(-thickness, 0.0, -fine_depth, 0.0, h, growth, h_max)
    nx, ny = len(xs), len(ys)
    X, Y = np.meshgrid(xs, ys)
    points = np.column_stack([X.ravel(), Y.ravel()])
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
    n0 = (j * nx + i).ravel()
    cells = np.column_stack([n0, n0 + 1, n0 + nx + 1, n0 + nx]).astype(np.int64)
    return Mesh(points=points, cells=cells, xs=xs, ys=ys,
                info={"h": h, "growth": growth, "h_max": h_max, "fine_x": tuple(fine_x),
                      "fine_depth": fine_depth})
