"""Render synthetic confocal x-z frames of a sphere indenting dyed PDMS, with ground truth.

Geometry in actual distances (m); ``x`` from the centre of the first column,
``z`` *downward* from the centre of the first row (``z = row · dz_nominal · f``).
The free surface far from the probe is at ``z = surface_z_m``.

* Surface: the sphere's lower surface inside the contact (half-widths ``a_lead``
  on the leading +x side, ``a_trail`` on the trailing −x side, both ≥ the Hertz
  ``a = sqrt(R d)``), and outside the Hertz displacement
  ``u(r) = [(2a² − r²) asin(a/r) + a sqrt(r² − a²)] / (πR)`` scaled to meet the
  sphere at each contact line (a wider trailing contact = the PDMS adhering
  and climbing the sphere; the tail keeps the 1/r far field).
* Fold: a dark self-contact line of width ``fold_width_m`` and contrast
  ``fold_contrast`` from the mouth (on the surface) along ``fold_angle_deg`` from
  the vertical toward −x, of length ``fold_length_m`` (the centre line from mouth
  to tip, the issue's fold size); a small V notch at the mouth when the mouth is on
  the free surface. A self-contact slit closes to zero width at its tip (a cusp,
  width ∝ u^{3/2} at a distance u from the tip; Karpitschka et al., arXiv
  1705.01630), so over the last ``fold_tip_taper_m`` the line's width falls as
  ``(u / taper)^{3/2}`` and ends at the tip (``fold_tip_taper_m = 0``: the earlier
  band with a round end half a width beyond the tip).
* Sphere dark, optionally with a thin bright reflective rim.
* Depth attenuation, bleaching ``exp(−t/τ)``, anisotropic Gaussian PSF in nominal
  coordinates on a 4× supersampled grid, pixel integration, Poisson photon noise,
  Gaussian read noise, offset, clipping at ``saturation`` and uint16 quantisation.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.ndimage import gaussian_filter

__all__ = ["Scene", "FrameState", "render_frame", "surface_profile", "photons_for_snr",
           "hertz_outer"]


@dataclass(frozen=True)
class Scene:
    """Imaging and sample parameters shared by every frame (SI units)."""

    nx: int = 256
    nz: int = 128
    dx_m: float = 0.2e-6
    dz_m: float = 0.2e-6           # nominal z step
    axial_scale: float = 1.642     # actual / nominal
    radius_m: float = 8.5e-6
    surface_z_m: float = 24e-6     # far-field surface, actual, downward from row 0
    psf_sigma_x_m: float = 0.13e-6
    psf_sigma_z_m: float = 0.33e-6  # nominal
    snr: float = 8.0
    background_photons: float = 1.0
    read_noise_photons: float = 1.5
    offset_counts: float = 100.0
    attenuation_m: float = 60e-6
    bleach_tau_frames: float = 400.0
    saturation: int = 65535
    rim: bool = False
    rim_thickness_m: float = 0.12e-6
    rim_brightness: float = 1.2
    fold_width_m: float = 0.5e-6
    fold_contrast: float = 0.9
    fold_tip_taper_m: float = 0.25e-6
    supersample: int = 4


@dataclass(frozen=True)
class FrameState:
    """What changes from frame to frame."""

    center_x_m: float = 25e-6
    depth_m: float = 3.4e-6
    a_lead_factor: float = 1.0
    a_trail_factor: float = 1.0
    sphere: bool = True
    fold_length_m: float = 0.0
    fold_mouth_x_m: float = float("nan")
    fold_angle_deg: float = 30.0
    brightness: float = 1.0        # extra multiplier (e.g. to saturate a frame)


def photons_for_snr(snr: float, background: float, read_noise: float) -> float:
    """Photons per pixel in bulk PDMS giving ``p / sqrt(p + b + σr²) = snr``."""
    s2 = snr * snr
    return float((s2 + np.sqrt(s2 * s2 + 4 * s2 * (background + read_noise ** 2))) / 2)


def hertz_outer(r: np.ndarray, a: float, radius: float) -> np.ndarray:
    """Hertz surface displacement outside the contact, ``r ≥ a`` (m)."""
    r = np.maximum(np.asarray(r, float), a)
    return ((2 * a * a - r * r) * np.arcsin(a / r) + a * np.sqrt(r * r - a * a)) / (np.pi * radius)


def _geometry(scene: Scene, st: FrameState) -> dict[str, float]:
    R, d = scene.radius_m, st.depth_m
    zc = scene.surface_z_m + d - R
    a = np.sqrt(R * d)
    a_l, a_t = a * st.a_lead_factor, a * st.a_trail_factor
    return {"R": R, "d": d, "zc": zc, "a": a, "a_lead": min(a_l, 0.999 * R),
            "a_trail": min(a_t, 0.999 * R)}


def surface_profile(scene: Scene, st: FrameState, x: np.ndarray) -> np.ndarray:
    """Surface z (actual, downward) at ``x`` without the fold notch (m)."""
    x = np.asarray(x, float)
    z = np.full_like(x, scene.surface_z_m)
    if not st.sphere or st.depth_m <= 0:
        return z
    g = _geometry(scene, st)
    R, zc, a, xc = g["R"], g["zc"], g["a"], st.center_x_m
    dxs = x - xc
    for side, a_s in ((1.0, g["a_lead"]), (-1.0, g["a_trail"])):
        on = (dxs * side) >= 0
        r = np.abs(dxs[on])
        z_edge = zc + np.sqrt(R * R - a_s * a_s)
        w_edge = z_edge - scene.surface_z_m
        inside = r <= a_s
        zz = np.empty_like(r)
        zz[inside] = zc + np.sqrt(R * R - r[inside] ** 2)
        u_edge = hertz_outer(np.array([a_s]), a, R)[0]
        zz[~inside] = scene.surface_z_m + w_edge * hertz_outer(r[~inside], a, R) / u_edge
        z[on] = zz
    return z


def _fold_geometry(scene: Scene, st: FrameState) -> dict[str, float] | None:
    if st.fold_length_m <= 0 or not np.isfinite(st.fold_mouth_x_m):
        return None
    xm = st.fold_mouth_x_m
    zm = float(surface_profile(scene, st, np.array([xm]))[0])
    th = np.deg2rad(st.fold_angle_deg)
    ux, uz = -np.sin(th), np.cos(th)
    return {"mouth_x_m": xm, "mouth_z_m": zm, "tip_x_m": xm + st.fold_length_m * ux,
            "tip_z_m": zm + st.fold_length_m * uz, "ux": ux, "uz": uz,
            "length_m": st.fold_length_m}


def render_frame(scene: Scene, st: FrameState, rng: np.random.Generator, frame: int = 0
                 ) -> tuple[np.ndarray, dict]:
    """Render one frame (uint16, shape (nz, nx)) and its ground truth.

    Returns
    -------
    image : ndarray of uint16, shape (nz, nx)
    truth : dict
        ``center_x_m``, ``center_z_m`` (actual, downward), ``radius_m``,
        ``depth_m``, ``far_field_z_m``, ``contact`` edges, ``fold`` (or None),
        ``surface_z_m`` per column, the state and the photon level.
    """
    ss = scene.supersample
    f = scene.axial_scale
    xs = (np.arange(scene.nx * ss) + 0.5) / ss * scene.dx_m - 0.5 * scene.dx_m
    zs = ((np.arange(scene.nz * ss) + 0.5) / ss * scene.dz_m - 0.5 * scene.dz_m) * f
    surf = surface_profile(scene, st, xs)
    fold = _fold_geometry(scene, st)
    if fold is not None and not _under_sphere(scene, st, fold["mouth_x_m"]):
        half = 0.3e-6
        v = np.clip(1 - np.abs(xs - fold["mouth_x_m"]) / half, 0, None)
        surf = surf + 0.3e-6 * v
    Z = zs[:, None]
    img = (Z > surf[None, :]).astype(np.float64)
    img *= np.exp(-np.clip(Z - scene.surface_z_m, 0, None) / scene.attenuation_m)
    g = _geometry(scene, st) if st.sphere else None
    if fold is not None:
        px, pz = xs[None, :] - fold["mouth_x_m"], Z - fold["mouth_z_m"]
        s_raw = px * fold["ux"] + pz * fold["uz"]
        s = np.clip(s_raw, 0, fold["length_m"])
        dist = np.hypot(px - s * fold["ux"], pz - s * fold["uz"])
        half = np.full_like(s, scene.fold_width_m / 2)
        if scene.fold_tip_taper_m > 0:   # cusp: the width closes to zero at the tip
            u = (fold["length_m"] - s) / scene.fold_tip_taper_m
            half *= np.clip(u, 0, 1) ** 1.5
            band = (dist <= half) & (s_raw <= fold["length_m"])
        else:
            band = dist <= half
        img[band] *= 1 - scene.fold_contrast
    if g is not None:
        rr = np.hypot(xs[None, :] - st.center_x_m, Z - g["zc"])
        img[rr < g["R"]] = 0.0
        if scene.rim:
            img[np.abs(rr - g["R"] + scene.rim_thickness_m / 2) <= scene.rim_thickness_m / 2] = (
                scene.rim_brightness)
    img = gaussian_filter(img, (scene.psf_sigma_z_m / (scene.dz_m / ss),
                                scene.psf_sigma_x_m / (scene.dx_m / ss)), mode="nearest")
    img = img.reshape(scene.nz, ss, scene.nx, ss).mean(axis=(1, 3))
    p = photons_for_snr(scene.snr, scene.background_photons, scene.read_noise_photons)
    lam = p * st.brightness * np.exp(-frame / scene.bleach_tau_frames) * img
    counts = rng.poisson(lam + scene.background_photons).astype(np.float64)
    counts += scene.read_noise_photons * rng.standard_normal(counts.shape) + scene.offset_counts
    image = np.clip(np.rint(counts), 0, scene.saturation).astype(np.uint16)
    cols = np.arange(scene.nx) * scene.dx_m
    level = p * st.brightness * np.exp(-frame / scene.bleach_tau_frames)
    truth = {"frame": frame, "photons": level,
             "sphere": bool(st.sphere), "radius_m": scene.radius_m,
             "far_field_z_m": scene.surface_z_m, "state": asdict(st),
             "surface_z_m": [float(v) for v in surface_profile(scene, st, cols)],
             "fold": None if fold is None else {k: float(v) for k, v in fold.items()
                                                if k not in ("ux", "uz")}}
    if g is not None:
        truth.update({"center_x_m": st.center_x_m, "center_z_m": g["zc"], "depth_m": g["d"],
                      "bottom_z_m": g["zc"] + g["R"], "a_m": g["a"],
                      "contact_lead_x_m": st.center_x_m + g["a_lead"],
                      "contact_trail_x_m": st.center_x_m - g["a_trail"],
                      "contact_lead_height_m": scene.surface_z_m - (g["zc"] + np.sqrt(
                          g["R"] ** 2 - g["a_lead"] ** 2)),
                      "contact_trail_height_m": scene.surface_z_m - (g["zc"] + np.sqrt(
                          g["R"] ** 2 - g["a_trail"] ** 2))})
    return image, truth


def _under_sphere(scene: Scene, st: FrameState, x: float) -> bool:
    if not st.sphere:
        return False
    g = _geometry(scene, st)
    return bool(-g["a_trail"] <= x - st.center_x_m <= g["a_lead"])
