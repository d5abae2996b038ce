"""Circle (sphere section) fits to the contact arc, robust on short, partly hidden arcs.

Coordinates are physical and isotropic (m), z downward; the sphere sits *above*
the arc (centre at smaller z). Methods:

* :func:`ransac_circle` — consensus on the contour points: with a known radius
  a 2-point model (the centre on the chord's bisector, above the chord), else a
  3-point model; vectorised over trials. Kåsa (``skimage.measure.CircleModel``)
  is biased small on short arcs and swallows the free surface at small d; Hough
  needs near-complete circles: neither is used.
* :func:`fit_circle_geometric` — Gauss-Newton on the geometric residual
  ``|p − c| − R`` with R fixed or free, started from the consensus circle.
* :func:`fit_circle_taubin` — Taubin's algebraic fit (nearly unbiased; a seed).

On a 20–40° half-arc the bottom point ``zc + R`` stays determined to ~0.1 px even
when R scatters by 10 %; fixing R at its known value cuts the bottom-point
scatter by ~30 % (valid only with the right radius and axial scale).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["CircleFit", "ransac_circle", "fit_circle_geometric", "fit_circle_taubin",
           "fit_axial_ratio"]


@dataclass(frozen=True)
class CircleFit:
    """A circle fitted to arc points (m, z downward).

    Attributes
    ----------
    success : bool
    xc, zc, radius : float
        Centre and radius, m.
    radius_fixed : bool
        Whether R was held at a given value.
    rms : float
        RMS geometric residual of the inliers, m.
    inliers : ndarray of bool
        Inlier mask over the input points.
    half_angle_deg : float
        Half-angle of the inlier arc seen from the centre.
    message : str
    """

    success: bool
    xc: float = float("nan")
    zc: float = float("nan")
    radius: float = float("nan")
    radius_fixed: bool = False
    rms: float = float("nan")
    inliers: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    half_angle_deg: float = float("nan")
    message: str = ""

    @property
    def bottom_z(self) -> float:
        """Lowest point of the circle (largest z), m."""
        return self.zc + self.radius

    def __bool__(self) -> bool:
        return self.success


def fit_circle_taubin(x: np.ndarray, z: np.ndarray) -> tuple[float, float, float]:
    """Taubin algebraic circle fit; returns ``(xc, zc, R)``."""
    x = np.asarray(x, float)
    z = np.asarray(z, float)
    mx, mz = x.mean(), z.mean()
    u, v = x - mx, z - mz
    w = u * u + v * v
    mw = w.mean()
    Z = np.column_stack([(w - mw) / (2 * np.sqrt(mw)), u, v])
    _, _, vt = np.linalg.svd(Z, full_matrices=False)
    a = vt[-1]
    a0 = a[0] / (2 * np.sqrt(mw))
    a = np.array([a0, a[1], a[2], -mw * a0])
    xc, zc = -a[1] / (2 * a[0]), -a[2] / (2 * a[0])
    r = np.sqrt(a[1] ** 2 + a[2] ** 2 - 4 * a[0] * a[3]) / (2 * abs(a[0]))
    return float(xc + mx), float(zc + mz), float(r)


def fit_circle_geometric(x: np.ndarray, z: np.ndarray, xc: float, zc: float, radius: float,
                         *, fix_radius: bool = True, iterations: int = 8
                         ) -> tuple[float, float, float, float]:
    """Geometric least-squares circle by Gauss-Newton.

    Parameters
    ----------
    x, z : ndarray
        Points, m.
    xc, zc, radius : float
        Start values, m.
    fix_radius : bool, default True
        Hold R at ``radius``.
    iterations : int, default 8

    Returns
    -------
    xc, zc, radius, rms : float
    """
    x = np.asarray(x, float)
    z = np.asarray(z, float)
    p = np.array([xc, zc, radius], float)
    for _ in range(iterations):
        dx, dz = x - p[0], z - p[1]
        rho = np.hypot(dx, dz) + 1e-30
        res = rho - p[2]
        J = np.column_stack([-dx / rho, -dz / rho, -np.ones_like(rho)])
        if fix_radius:
            J = J[:, :2]
        step, *_ = np.linalg.lstsq(J, -res, rcond=None)
        if fix_radius:
            p[:2] += step
        else:
            p += step
        if np.max(np.abs(step)) < 1e-12:
            break
    rho = np.hypot(x - p[0], z - p[1])
    return float(p[0]), float(p[1]), float(p[2]), float(np.sqrt(np.mean((rho - p[2]) ** 2)))


def _centres_two_point(x: np.ndarray, z: np.ndarray, i: np.ndarray, j: np.ndarray, R: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    mx, mz = (x[i] + x[j]) / 2, (z[i] + z[j]) / 2
    dx, dz = x[j] - x[i], z[j] - z[i]
    c = np.hypot(dx, dz)
    ok = (c > 0) & (c < 2 * R)
    h = np.sqrt(np.clip(R * R - (c / 2) ** 2, 0, None))
    nx, nz = -dz / np.where(c > 0, c, 1), dx / np.where(c > 0, c, 1)
    flip = nz > 0                    # choose the normal pointing up (towards smaller z)
    nx, nz = np.where(flip, -nx, nx), np.where(flip, -nz, nz)
    return mx + h * nx, mz + h * nz, ok


def _centres_three_point(x, z, i, j, k):
    ax, az, bx, bz, cx, cz = x[i], z[i], x[j], z[j], x[k], z[k]
    d = 2 * (ax * (bz - cz) + bx * (cz - az) + cx * (az - bz))
    ok = np.abs(d) > 1e-30
    d = np.where(ok, d, 1)
    a2, b2, c2 = ax * ax + az * az, bx * bx + bz * bz, cx * cx + cz * cz
    ux = (a2 * (bz - cz) + b2 * (cz - az) + c2 * (az - bz)) / d
    uz = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
    return ux, uz, np.hypot(ax - ux, az - uz), ok


def ransac_circle(x: np.ndarray, z: np.ndarray, *, radius: float | None = None,
                  threshold: float = 0.12e-6, n_trials: int = 200,
                  radius_range: tuple[float, float] = (2e-6, 60e-6),
                  rng: np.random.Generator | None = None, refine: bool = True) -> CircleFit:
    """Robust circle through arc points, the centre above the arc.

    Parameters
    ----------
    x, z : ndarray
        Candidate points (m, z downward).
    radius : float, optional
        Known radius, m: 2-point consensus and fixed-R refit. None: 3-point
        consensus within ``radius_range`` and free-R refit.
    threshold : float, default 0.12 µm
        Inlier distance, m.
    n_trials : int, default 200
    radius_range : (float, float)
        Allowed radii for free fits, m.
    rng : numpy.random.Generator, optional
        Default: seeded with 0 (deterministic).
    refine : bool, default True
        Geometric refit on the inliers (and a second inlier pass).

    Returns
    -------
    CircleFit
    """
    x = np.asarray(x, float)
    z = np.asarray(z, float)
    n = x.size
    if n < 5:
        return CircleFit(False, message=f"too few points ({n})")
    rng = rng if rng is not None else np.random.default_rng(0)
    if radius is not None:
        i = rng.integers(0, n, n_trials)
        j = rng.integers(0, n, n_trials)
        ux, uz, ok = _centres_two_point(x, z, i, j, radius)
        ur = np.full(n_trials, radius)
        ok &= np.abs(x[i] - x[j]) > 4 * threshold
    else:
        i, j, k = (rng.integers(0, n, n_trials) for _ in range(3))
        ux, uz, ur, ok = _centres_three_point(x, z, i, j, k)
        ok &= (ur > radius_range[0]) & (ur < radius_range[1])
        ok &= uz < np.minimum(np.minimum(z[i], z[j]), z[k])
    if not ok.any():
        return CircleFit(False, message="no valid consensus sample")
    ux, uz, ur = ux[ok], uz[ok], ur[ok]
    dist = np.abs(np.hypot(x[None, :] - ux[:, None], z[None, :] - uz[:, None]) - ur[:, None])
    inl = dist < threshold
    # points inside the circle (PDMS where the sphere would be) count against it
    rho = np.hypot(x[None, :] - ux[:, None], z[None, :] - uz[:, None])
    inside = rho < ur[:, None] - 3 * threshold
    score = inl.sum(axis=1) - 2 * inside.sum(axis=1)
    b = int(np.argmax(score))
    xc, zc, R = float(ux[b]), float(uz[b]), float(ur[b])
    mask = inl[b]
    rms = float(np.sqrt(np.mean(dist[b][mask] ** 2))) if mask.any() else float("nan")
    if refine and mask.sum() >= 3:
        for _ in range(2):
            xc, zc, R, rms = fit_circle_geometric(x[mask], z[mask], xc, zc,
                                                  radius if radius is not None else R,
                                                  fix_radius=radius is not None)
            mask = np.abs(np.hypot(x - xc, z - zc) - R) < threshold
            if mask.sum() < 3:
                break
    if mask.sum() < 3:
        return CircleFit(False, message="consensus lost in refit")
    ang = np.degrees(np.arcsin(np.clip((x[mask].max() - x[mask].min()) / (2 * R), 0, 1)))
    return CircleFit(True, xc, zc, R, radius is not None, rms, mask, float(ang), "ok")


def fit_axial_ratio(x: np.ndarray, z: np.ndarray, radius: float, xc: float, zc: float,
                    *, iterations: int = 12) -> float:
    """Fit ``k`` in ``(x − xc)² + k² (z − zc)² = R²`` (R known) to a cap; returns ``k``.

    A sphere imaged with an axial scale ``f_a`` while the true one is ``f_t`` is
    this ellipse with ``k = f_t / f_a`` (its bottom curvature radius is ``k R``),
    so ``f_t ≈ k · f_a``. Gauss-Newton on the residual
    ``sqrt((x − xc)² + k² (z − zc)²) − R`` in (xc, zc, k); NaN when it fails.
    """
    x = np.asarray(x, float)
    z = np.asarray(z, float)
    if x.size < 6:
        return float("nan")
    p = np.array([xc, zc, 1.0])
    for _ in range(iterations):
        dx, dz = x - p[0], z - p[1]
        rho = np.sqrt(dx * dx + (p[2] * dz) ** 2) + 1e-30
        res = rho - radius
        J = np.column_stack([-dx / rho, -p[2] ** 2 * dz / rho, p[2] * dz * dz / rho])
        step, *_ = np.linalg.lstsq(J, -res, rcond=None)
        p += step
        if not np.all(np.isfinite(p)) or p[2] <= 0:
            return float("nan")
        if abs(step[2]) < 1e-9:
            break
    return float(p[2])
