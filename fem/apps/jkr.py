"""Pull-off of a rigid cylinder from an adhesive layer: the cohesive law against JKR.

For a rigid cylinder of radius ``R`` on an incompressible half-space (plane strain,
``E* = 4 mu``) with adhesion energy ``W``, JKR theory (Barquins 1988; Chaudhury et al.,
J. Appl. Phys. 80, 30 (1996)) gives the line load ``P = pi mu a^2 / R - sqrt(8 pi mu W a)``
at the contact half-width ``a`` and the load-controlled pull-off (the minimum of ``P``)

    P_c = -(3/4) (16 pi mu W^2 R)^(1/3)   at   a_c = (W R^2 / (2 pi mu))^(1/3).

A cohesive law of strength ``sigma_max`` approaches it when the Maugis parameter
``lambda = 2 sigma_max (R / (pi W E*^2))^(1/3)`` is large (Baney & Hui 1997). The
cohesive zone is then short, ``l = (9 pi / 32) E* W / sigma_max^2`` (Rice), and must be
resolved by several surface elements. Under displacement control the minimum of the
normal force along the retraction equals ``P_c`` (the force passes through the minimum
stably; the snap comes later).
"""

from __future__ import annotations

import numpy as np

from fem.post.output import line_forces
from fem.problem.scene import Scene, build
from fem.solve.solver import run

__all__ = ["jkr_cylinder", "jkr_pulloff_scene", "maugis_parameter", "run_pulloff"]


def jkr_cylinder(radius: float, W: float, mu: float) -> tuple[float, float]:
    """JKR pull-off line force (N/m, negative) and contact half-width (m) of a cylinder.

    Parameters
    ----------
    radius : float
        Cylinder radius in m.
    W : float
        Adhesion energy in J/m^2.
    mu : float
        Shear modulus of the incompressible substrate in Pa.
    """
    P_c = -0.75 * (16 * np.pi * mu * W**2 * radius) ** (1 / 3)
    a_c = (W * radius**2 / (2 * np.pi * mu)) ** (1 / 3)
    return float(P_c), float(a_c)


def maugis_parameter(sigma_max: float, radius: float, W: float, mu: float) -> float:
    """``lambda = 2 sigma_max (R / (pi W E*^2))^(1/3)`` with ``E* = 4 mu`` (plane strain)."""
    return float(2 * sigma_max * (radius / (np.pi * W * (4 * mu) ** 2)) ** (1 / 3))


def jkr_pulloff_scene(radius: float, W: float, lam: float, mu: float = 1.89e3,
                      per_zone: float = 6.0, h: float | None = None,
                      stiffness_ratio: float = 200.0, tangent: str = "implex",
                      contact: float = 1.6) -> tuple[Scene, dict]:
    """A pull-off scene whose interface has Maugis parameter ``lam``.

    Parameters
    ----------
    radius, W, mu : float
        Cylinder radius (m), adhesion energy (J/m^2), shear modulus (Pa).
    lam : float
        Maugis parameter; sets ``sigma_max`` and ``delta_f = 2 W / sigma_max``.
    per_zone : float
        Surface elements per cohesive-zone length (ignored when ``h`` is given).
    h : float, optional
        Surface element in m.
    stiffness_ratio : float
        ``delta_f / delta_0``: the initial stiffness is ``K = ratio sigma_max / delta_f``.
    contact : float
        Intended bonded half-width at the deepest point over ``a_c`` (> 1: the
        retraction peels the contact down through ``a_c``); it sets the depth.

    Returns
    -------
    scene : Scene
    info : dict
        ``sigma_max`` (Pa), ``delta_f``, ``zone_length``, ``h``, ``a_c``, ``radius`` (m),
        ``P_jkr`` (N/m), ``lam``.
    """
    E = 4 * mu
    sigma = lam / (2 * (radius / (np.pi * W * E**2)) ** (1 / 3))
    delta_f = 2 * W / sigma
    zone = 9 * np.pi / 32 * E * W / sigma**2
    h = zone / per_zone if h is None else float(h)
    P_c, a_c = jkr_cylinder(radius, W, mu)
    if not contact > 1.0:
        raise ValueError(f"contact must exceed 1 (the pull-off is at a_c), not {contact!r}")
    a_max = contact * a_c  # bonded half-width before the pull-off
    depth = 2.5 * a_max**2 / (2 * radius)  # a 2D layer indents deeper than sqrt(2 R d)
    H = 30 * a_c
    step = 0.01 * a_c  # probe travel per increment at most
    scene = Scene.from_dict({
        "geometry": {"radius": radius, "substrate_width": 2 * H, "substrate_thickness": H},
        "material": {"shear_modulus": mu, "bulk_ratio": 2000},
        "loading": {"depth": depth, "approach_speed": 1e-6, "hold": 0.0, "slide_speed": 1e-6,
                    "slide_distance": 0.0, "retract_distance": depth + 4 * a_c},
        "mesh": {"surface_element": h, "growth": 1.2, "fine_margin": 0.25 * a_c,
                 "fine_depth": max(4 * h, zone), "max_element": H / 10},
        "interface": {"sigma_max": sigma, "delta_f": delta_f,
                      "stiffness": stiffness_ratio * sigma / delta_f, "tangent": tangent},
        "selfcontact": {"enabled": False},
        "solver": {"initial_increment": step / 1e-6, "max_increment": step / 1e-6,
                   "min_increment": 1e-4 * step / 1e-6, "rtol": 1e-4, "max_iterations": 25},
    })
    info = {"sigma_max": sigma, "delta_f": delta_f, "zone_length": zone, "h": h, "a_c": a_c,
            "radius": radius, "P_jkr": P_c, "lam": lam}
    return scene, info


def run_pulloff(scene: Scene) -> dict:
    """Run the approach and retraction; the minimum normal line force and the history.

    Returns
    -------
    dict
        ``P_min`` (N/m, the most tensile normal line force of the retraction),
        ``history`` ((n, 3) array: time s, probe height m, normal line force N/m),
        ``success``, ``message``, ``increments``, ``dofs``.
    """
    built = build(scene)
    rows = []

    def record(t, u, iterations):
        rows.append((t, built.path.position(t)[1], line_forces(built, u)[1]))
        P = np.array(rows)[:, 2]
        if P.min() < 0 and P[-1] > 0.5 * P.min():  # past the minimum and detaching
            return "past the pull-off"
        return None

    res = run(built.model, built.path, built.options, on_converged=record)
    hist = np.array(rows) if rows else np.zeros((0, 3))
    P_min = float(hist[:, 2].min()) if len(hist) else float("nan")
    return {"P_min": P_min, "history": hist, "success": res.success, "message": res.message,
            "increments": res.increments, "dofs": built.mesh.n_dofs}
