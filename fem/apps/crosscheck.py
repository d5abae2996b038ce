"""The same frictionless indentation in FElupe (independent cross-check and benchmark peer).

FElupe is a test/benchmark dependency only (``afmconfocal[test]``); it is imported when
these functions are called. FElupe runs in um and nN (mu = 1.89 nN/um^2 for 1.89 kPa)
so that its absolute ``eps = 1e-3`` in the relative residual check is negligible.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

import numpy as np

from fem.solve.linsolve import single_threaded_blas

__all__ = ["FelupeRun", "felupe_indentation"]

_L, _F = 1e-6, 1e-9  # um, nN in SI


@dataclass
class FelupeRun:
    """FElupe results along prescribed probe depths.

    Attributes
    ----------
    depth : ndarray
        Indentation depth per increment in m.
    normal_force : ndarray
        Normal line force in N/m per increment.
    iterations : list of int
        Newton iterations per increment.
    wall_time : float
        Time for all increments in s (setup excluded).
    """

    depth: np.ndarray
    normal_force: np.ndarray
    iterations: list
    wall_time: float


def felupe_indentation(built, depths: np.ndarray, tol: float = 1e-8,
                       single_thread: bool = False) -> FelupeRun:
    """Indent FElupe's model of ``built`` (same mesh, material, penalty) to ``depths``.

    Parameters
    ----------
    built : fem.problem.scene.Built
        The model whose mesh, material, boundary conditions and contact penalty are copied.
        The uniform penalty of the fine band is used (contact must stay inside the band).
    depths : ndarray
        Probe depths in m (one increment each, from an initial touch at depth 0).
    tol : float
        FElupe's relative residual tolerance.
    single_thread : bool
        Run FElupe with single-threaded BLAS (as fem runs); default: FElupe as shipped.

    Returns
    -------
    FelupeRun
    """
    import felupe as fe

    m, solid_ = built.mesh, built.solid
    R = built.probe.radius / _L
    mesh = fe.Mesh(m.points / _L, m.cells, "quad")
    mesh.update(points=np.vstack([mesh.points, [0.0, R]]))
    cp = mesh.npoints - 1
    region = fe.RegionQuad(mesh)
    u = fe.FieldPlaneStrain(region, dim=2)
    field = fe.FieldContainer([u])
    stress = _F / _L**2
    solid = fe.SolidBodyNearlyIncompressible(fe.NeoHooke(mu=solid_.mu / stress), field,
                                             bulk=solid_.kappa / stress)
    k = float(built.probe.k[np.argmin(np.abs(built.probe.X[:, 0]))])  # centre of the band
    contact = fe.ContactRigidCylinder(field, points=m.top, centerpoint=cp, radius=R,
                                      multiplier=k / stress)
    mask = np.zeros(mesh.npoints, dtype=bool)
    mask[cp] = True
    x0, x1 = m.xs[0] / _L, m.xs[-1] / _L
    y0 = m.ys[0] / _L
    bc = built.scene.boundary
    bounds = {"cx": fe.Boundary(u, mask=mask, skip=(0, 1)),
              "cy": fe.Boundary(u, mask=mask, skip=(1, 0))}
    if bc.bottom == "fixed":
        bounds["bottom"] = fe.Boundary(u, fy=y0)
    else:
        bounds["bottom"] = fe.Boundary(u, fy=y0, skip=(1, 0))
    if bc.sides == "roller":
        bounds["left"] = fe.Boundary(u, fx=x0, skip=(0, 1))
        bounds["right"] = fe.Boundary(u, fx=x1, skip=(0, 1))
    elif bc.sides == "fixed":
        bounds["left"] = fe.Boundary(u, fx=x0)
        bounds["right"] = fe.Boundary(u, fx=x1)
    step = fe.Step([solid, contact], ramp={bounds["cy"]: -np.asarray(depths) / _L},
                   boundaries=bounds)
    forces, iterations = [], []
    t0 = time.perf_counter()
    try:
        with single_threaded_blas() if single_thread else contextlib.nullcontext():
            for res in step.generate(x0=field, tol=tol, verbose=0):
                iterations.append(int(res.iterations))
                forces.append(-res.fun.reshape(-1, 2)[cp, 1] * _F / _L)
    except Exception as exc:
        k = len(iterations)
        raise RuntimeError(f"FElupe did not converge in increment {k + 1} of {len(depths)} "
                           f"(depth {depths[k] * 1e6:.4g} um): {exc}") from exc
    wall = time.perf_counter() - t0
    return FelupeRun(np.asarray(depths), np.array(forces), iterations, wall)
