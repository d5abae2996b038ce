"""Virtual confocal x-z-t stack of a fem run, rendered from the deformed mesh.

Each frame is one of fem's snapshots (end of the hold, then every snapshot interval of the
slide), taken at the stage-synchronised frame time ``t_0 + i·Δt`` (Δt = snapshot interval /
slide speed; fem's snapshot at the first converged increment past that travel is the
frame's state, and its own time and travel are in the truth; :func:`frame_snapshots`).
The image follows the probe (the stage carries the substrate past it); the probe sits at
``probe_column`` less its lateral lag F_L / k_lat.

What the microscope sees (:class:`~afmconfocal.virtual.Microscope`):

* **dyed substrate**: the union of fem's deformed cells (beyond the mesh's side edges the
  free surface continues flat at the edge node's height);
* **unlabelled skin**: every dyed point within ``skin_thickness_m`` of the deformed
  surface polyline is dark (capsules around the surface segments, in actual distances), so
  where the surface folds onto itself the two faces' skins make a dark line twice as
  thick;
* **dark probe**: the sphere's x-z section through its centre (radius R);
* depth attenuation, a Gaussian PSF (lateral σ and nominal axial σ from NA and the
  wavelengths) on a supersampled grid in *nominal* z (actual z / axial scale), pixel
  integration, Poisson photon noise at the stated bulk SNR, Gaussian read noise, offset,
  uint16.

Per-frame truth (fem's: the fold size from fem's history, the fold's geometry from fem's
self-contact item replayed over the snapshots; in the image's coordinates: x from the
first column centre, z actual and downward from the first row centre, m): probe centre,
depth (fem's ``z_m``, below the undeformed surface ``far_field_z_m``) and
``depth_edges_m`` (below the mean height of the deformed surface in the outer
``EDGE_BAND_M`` of each side of the frame:
a plane-strain incompressible substrate lifts its whole free surface by the volume the
probe displaces, which a 3D contact does not, so no undeformed surface is in view),
fold size (half the contour length of the surface stretch enclosed by self-contact, as
:mod:`fem.physics.folds`), the fold's mouth (midpoint of the stretch's two ends, where the
surfaces part) and tip (the point half-way along the stretch), and whether the fold
counts (size ≥ fem's threshold ``max(min_size, min_elements·h)``); and the geometric
crease size (:func:`crease_size`: faces closed to below 0.1 µm, with or without fem's
contact pairs). The crease is the fold truth of what a confocal sees (faces 0.01-0.05 µm
apart image like faces in contact; all slits of the frame together): the confocal fold
criteria (``benchmarks/bench_virtual_confocal.py``, ``tests/virtual``) are held to it, and
fem's self-contact fold (``fold_size_m``, ``fold_detected``) is kept beside it.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter

from afmconfocal.virtual.instruments import LEVER, MICROSCOPE, Lever, Microscope
from afmconfocal.virtual.result import FemResult, Snapshot

__all__ = ["render_stack", "render_frame", "render_reference", "frame_snapshots", "fold_truth",
           "photons_for_snr", "PRE_CONTACT_GAP_M", "crease_size", "CREASE_GAP_M"]

_SHIFT = 4  # cv2 fixed-point bits: 1/16 of a supersampled pixel
#: Width of the frame-edge bands whose mean surface height is the visible reference, m.
EDGE_BAND_M = 5e-6
#: Face gap below which a stretch of the deformed surface counts as a closed crease in
#: :func:`crease_size` (half the skin thickness of :data:`MICROSCOPE`: the two faces'
#: skins overlap, so the image cannot tell it from a self-contact), m.
CREASE_GAP_M = 0.1e-6
#: Height of the probe's lowest point above the undeformed surface in the pre-contact
#: reference frames (:func:`render_reference`), m.
PRE_CONTACT_GAP_M = 3e-6


def photons_for_snr(snr: float, background: float, read_noise: float) -> float:
    """Photons per pixel in bulk PDMS giving ``p / sqrt(p + b + σ_r²) = snr``."""
    s2 = snr * snr
    return float((s2 + np.sqrt(s2 * s2 + 4 * s2 * (background + read_noise ** 2))) / 2)


def frame_snapshots(result: FemResult) -> tuple[list[Snapshot], float, float]:
    """The snapshots that make the stack, the frame interval Δt and fem's time of frame 0.

    The stage triggers frame k when it has moved k snapshot intervals (the scene's
    ``[output] snapshot_interval``, default 1 µm): frame 0 is the end of the hold, frame k
    the snapshot fem took at the first converged increment past k intervals (or, where one
    increment stepped over a multiple, the snapshot nearest in time); Δt = interval / slide
    speed. The stack ends with the last slide snapshot.
    """
    snaps = result.snapshots()
    ph = result.phases()
    if "slide" not in ph:
        raise ValueError(f"{result.path}: the run has no slide, so no stack")
    t_s0, t_s1 = ph["slide"]
    slide = [s for s in snaps if t_s0 + 1e-9 < s.time_s <= t_s1 + 1e-9]
    if len(slide) < 2:
        raise ValueError(f"{result.path}: fewer than 2 slide snapshots")
    interval = float((result.scene.get("output") or {}).get("snapshot_interval", 1e-6))
    dt = interval / float(result.scene["loading"]["slide_speed"])
    start = [s for s in snaps if abs(s.time_s - t_s0) <= 1e-9 * max(1.0, t_s0)]
    pool = start + slide
    t0 = start[0].time_s if start else slide[0].time_s
    x0 = start[0].x_m if start else slide[0].x_m
    step = np.floor((np.array([s.x_m for s in pool]) - x0) / interval + 1e-6).astype(int)
    times = np.array([s.time_s for s in pool])
    out: list[Snapshot] = []
    for k in range(int(step.max()) + 1):
        hit = np.flatnonzero(step == k)
        j = int(hit[0]) if hit.size else int(np.argmin(np.abs(times - (t0 + k * dt))))
        out.append(pool[j])
    return out, dt, t0


class _Folds:
    """fem's self-contact item, to find the folds of a snapshot as fem does."""

    def __init__(self, result: FemResult) -> None:
        from fem.problem.scene import build

        sc = result.fem_scene()
        self.built = build(sc) if sc.selfcontact.enabled else None
        if self.built is not None:
            self.sc = self.built.item("selfcontact")
            self._u = np.zeros(self.built.mesh.n_dofs)
            f = sc.folds
            self.threshold = max(f.min_size, f.min_elements * self.built.mesh.h_min)

    def __call__(self, u: np.ndarray) -> list[dict]:
        """Every fold of state ``u`` (mesh coordinates): size, mouth, tip, stretch."""
        if self.built is None:
            return []
        from fem.physics.folds import fold_spans

        uu = u.ravel()
        # fem keeps a pair history (a pair counts only if its slave came from outside):
        # replay it from the last state given, in sub-steps of at most h/4 per node
        # (call in time order; the first call starts from the undeformed mesh)
        du = uu - self._u
        n_sub = max(1, int(np.ceil(np.abs(du[self.sc.dofs]).max() / (0.25 * self.sc.h))))
        for j in range(1, n_sub):
            self.sc.commit(self._u + du * (j / n_sub))
        slaves, masters, *_ = self.sc.active_pairs(uu)
        x = self.sc.positions(uu)
        self.sc.commit(uu)
        self._u = uu.copy()
        out = []
        for a, b, size in fold_spans(slaves, masters, x):
            seg = np.hypot(*np.diff(x[a:b + 1], axis=0).T)
            s = np.concatenate([[0.0], np.cumsum(seg)])
            half = 0.5 * s[-1]
            tip = np.array([np.interp(half, s, x[a:b + 1, 0]), np.interp(half, s, x[a:b + 1, 1])])
            out.append({"size_m": float(size), "mouth": 0.5 * (x[a] + x[b]), "tip": tip,
                        "stretch": x[a:b + 1].copy()})
        return out


def crease_size(top: np.ndarray, x_center_m: float, *, gap_m: float = CREASE_GAP_M,
                half_width_m: float = 15e-6, step_m: float = 25e-9) -> float:
    """Geometric crease size of a deformed surface polyline, m (truth, no fem item).

    Half the contour length of the surface points (the polyline ``top`` (mesh x, y, m)
    within ``half_width_m`` of ``x_center_m``, resampled every ``step_m``) that lie
    within ``gap_m`` of a part of the surface more than ``2 (gap_m + step_m)`` away
    along the contour (a smooth surface has no such pair: only a bend sharper than
    a radius of about ``gap_m / 2`` makes one): the faces of a crease that are closed
    to below ``gap_m``, whether or not fem's self-contact item counts them (a crease
    whose faces approach to 0.01-0.05 µm without a contact pair is closed to the
    microscope). For one
    closed slit it is the slit's length, like fem's half contour of the enclosed stretch.
    """
    from scipy.spatial import cKDTree

    x = np.asarray(top, float)
    x = x[np.abs(x[:, 0] - x_center_m) < half_width_m]
    if len(x) < 3:
        return 0.0
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(x, axis=0).T))])
    ss = np.arange(0.0, s[-1], step_m)
    p = np.column_stack([np.interp(ss, s, x[:, 0]), np.interp(ss, s, x[:, 1])])
    pairs = cKDTree(p).query_pairs(gap_m, output_type="ndarray")
    if len(pairs) == 0:
        return 0.0
    far = np.abs(ss[pairs[:, 0]] - ss[pairs[:, 1]]) > 2 * gap_m + 2 * step_m
    hit = np.zeros(len(p), bool)
    hit[pairs[far].ravel()] = True
    return float(0.5 * hit.sum() * step_m)


def fold_truth(result: FemResult) -> _Folds:
    """A callable giving fem's folds of a displacement field (see :class:`_Folds`)."""
    return _Folds(result)


def _capsules(x: np.ndarray, near: np.ndarray, t: float, sides: int = 12
              ) -> list[np.ndarray]:
    """Convex polygons covering every point within ``t`` of the polyline ``x`` (m):
    a rectangle per segment and a polygon circumscribing the disk at each node."""
    out = []
    d = np.diff(x, axis=0)
    length = np.maximum(np.hypot(*d.T), 1e-300)
    n = np.stack([-d[:, 1], d[:, 0]], 1) / length[:, None] * t
    for i in np.flatnonzero(near[:-1] | near[1:]):
        out.append(np.array([x[i] + n[i], x[i + 1] + n[i], x[i + 1] - n[i], x[i] - n[i]]))
    ang = 2 * np.pi * np.arange(sides) / sides
    ring = np.stack([np.cos(ang), np.sin(ang)], 1) * t / np.cos(np.pi / sides)
    out += [x[i] + ring for i in np.flatnonzero(near)]
    return out


def render_frame(result: FemResult, snap: Snapshot, lateral_force_N: float,
                 rng: np.random.Generator, microscope: Microscope = MICROSCOPE,
                 lever: Lever = LEVER) -> tuple[np.ndarray, dict]:
    """Render one snapshot; returns the uint16 frame (nz, nx) and its geometry.

    The geometry dict has ``to_image`` (mesh (x, y) → image (x, z actual)), the probe
    centre in image coordinates, the photon level and the noise-free supersampled
    object (``object``: dye 1, skin / probe / air 0, before attenuation and PSF).
    """
    m = microscope
    ss, f = m.supersample, m.axial_scale
    R = result.radius_m
    x_probe, y_probe = snap.x_m, R - snap.z_m
    x0_img = m.probe_column * m.dx_m - lateral_force_N / lever.lateral_stiffness_N_per_m
    z_surf = m.surface_row * m.dz_m * f

    def to_image(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, float)
        return np.stack([x0_img + (p[..., 0] - x_probe), z_surf - p[..., 1]], -1)

    def to_px(q: np.ndarray) -> np.ndarray:
        """Image (x, z actual) → supersampled pixel coordinates (fixed point)."""
        u = q[..., 0] * ss / m.dx_m + 0.5 * (ss - 1)
        v = q[..., 1] / f * ss / m.dz_m + 0.5 * (ss - 1)
        return np.rint(np.stack([u, v], -1) * (1 << _SHIFT)).astype(np.int32)

    W, H = m.nx * ss, m.nz * ss
    pts = result.points + snap.displacement
    img_pts = to_image(pts)
    cells = result.cells
    cx = img_pts[cells, 0]
    cz = img_pts[cells, 1]
    xmax_img, zmax_img = m.nx * m.dx_m, m.nz * m.dz_m * f
    vis = (cx.max(1) > -m.dx_m) & (cx.min(1) < xmax_img) & (cz.min(1) < zmax_img)
    dye = np.zeros((H, W), np.uint8)
    for poly in to_px(img_pts[cells[vis]]):
        cv2.fillConvexPoly(dye, poly, 1, lineType=cv2.LINE_8, shift=_SHIFT)
    # the free surface beyond the mesh's side edges (flat at the edge nodes' height)
    top = pts[result.top]
    t_skin = m.skin_thickness_m
    ribbons = []
    for edge, span in ((top[0], -1e-3), (top[-1], 1e-3)):  # 1 mm: past any field of view
        quad = np.array([edge, edge + [span, 0.0], edge + [span, -1e-3], edge + [0.0, -1e-3]])
        cv2.fillPoly(dye, [to_px(to_image(quad))], 1, lineType=cv2.LINE_8, shift=_SHIFT)
        ribbons.append(np.array([edge, edge + [span, 0.0], edge + [span, -t_skin],
                                 edge + [0.0, -t_skin]]))
    # unlabelled skin: every dyed point within t_skin of the deformed surface (capsules
    # around the surface segments: a self-contact line gets both sides' skins)
    near = (to_image(top)[:, 0] > -2e-6) & (to_image(top)[:, 0] < xmax_img + 2e-6)
    skin = np.zeros((H, W), np.uint8)
    for poly in ribbons + _capsules(top, near, t_skin):
        cv2.fillConvexPoly(skin, to_px(to_image(poly)), 1, lineType=cv2.LINE_8, shift=_SHIFT)
    img = (dye.astype(bool) & ~skin.astype(bool)).astype(np.float64)
    xs = (np.arange(W) + 0.5) / ss * m.dx_m - 0.5 * m.dx_m
    zs = ((np.arange(H) + 0.5) / ss * m.dz_m - 0.5 * m.dz_m) * f
    img *= np.exp(-np.clip(zs - z_surf, 0, None) / m.attenuation_m)[:, None]
    c_img = to_image(np.array([x_probe, y_probe]))
    rr = np.hypot(xs[None, :] - c_img[0], zs[:, None] - c_img[1])
    img[rr < R] = 0.0
    obj = img.copy()
    img = gaussian_filter(img, (m.psf_sigma_z_nominal_m / (m.dz_m / ss),
                                m.psf_sigma_x_m / (m.dx_m / ss)), mode="nearest")
    img = img.reshape(m.nz, ss, m.nx, ss).mean(axis=(1, 3))
    p = photons_for_snr(m.snr, m.background_photons, m.read_noise_photons)
    counts = rng.poisson(p * img + m.background_photons).astype(np.float64)
    counts += m.read_noise_photons * rng.standard_normal(counts.shape) + m.offset_counts
    frame = np.clip(np.rint(counts), 0, 65535).astype(np.uint16)
    surf = to_image(top)
    cols = np.arange(m.nx) * m.dx_m
    edge = (cols <= EDGE_BAND_M) | (cols >= cols[-1] - EDGE_BAND_M)
    order = np.argsort(surf[:, 0])
    z_edges = float(np.interp(cols[edge], surf[order, 0], surf[order, 1]).mean())
    return frame, {"to_image": to_image, "center": c_img, "photons": p,
                   "far_field_z_m": z_surf, "edge_surface_z_m": z_edges, "object": obj}


def render_stack(result: FemResult, rng: np.random.Generator,
                 microscope: Microscope = MICROSCOPE, lever: Lever = LEVER, *,
                 clock_offset_s: float = 0.0) -> tuple[np.ndarray, list[dict], float]:
    """Render the stack of ``result``; returns frames (t, z, x), per-frame truth and Δt.

    ``clock_offset_s`` is added to fem's times to give the frame times on the lateral
    test file's clock (:func:`afmconfocal.virtual.lateral.file_clock_offset_s`).
    """
    snaps, dt, t0 = frame_snapshots(result)
    folds = _Folds(result)
    # fem's folds of every snapshot up to the last frame, in time order (the pair history)
    last = snaps[-1].index
    found_by = {sn.index: folds(sn.displacement) for sn in result.snapshots()
                if sn.index <= last}
    frames, truths = [], []
    R = result.radius_m
    t_nom = t0 + dt * np.arange(len(snaps))
    stage_x = result.kinematics_at(t_nom)[0]
    for i, sn in enumerate(snaps):
        fl = float(result.force_at(np.array([sn.time_s]))[0][0])
        frame, geo = render_frame(result, sn, fl, rng, microscope, lever)
        to_image = geo["to_image"]
        found = found_by[sn.index]
        # the size is fem's own (history row of the snapshot's increment); the geometry is
        # that of the replayed fold nearest in size (the replay of the pair history can
        # differ from fem's through a snap between snapshots)
        h = result.history
        size = float(np.interp(sn.time_s, h["time_s"], h["fold_size_m"]))
        big = min(found, key=lambda d: abs(d["size_m"] - size)) if found and size > 0 else None
        row = {"frame": i, "t_s": float(t_nom[i] + clock_offset_s),
               "stage_x_m": float(stage_x[i] + fl / lever.lateral_stiffness_N_per_m),
               "fem_time_s": sn.time_s, "fem_x_m": sn.x_m, "fem_snapshot": sn.index,
               "fem_label": sn.label,
               "center_x_m": float(geo["center"][0]), "center_z_m": float(geo["center"][1]),
               "radius_m": R, "depth_m": sn.z_m, "d_over_R": sn.z_m / R,
               "far_field_z_m": geo["far_field_z_m"],
               "depth_edges_m": float(geo["center"][1] + R - geo["edge_surface_z_m"]),
               "edge_surface_z_m": geo["edge_surface_z_m"], "F_L_N": fl,
               "self_contact": size > 0,
               "fold_detected": bool(folds.built is not None and size >= folds.threshold),
               "fold_size_m": size,
               "fold_replay_size_m": big["size_m"] if big is not None else 0.0,
               "crease_size_m": crease_size(result.points[result.top]
                                            + sn.displacement[result.top], sn.x_m)}
        if big is not None:
            mo, tp = to_image(big["mouth"]), to_image(big["tip"])
            row.update(fold_mouth_x_m=float(mo[0]), fold_mouth_z_m=float(mo[1]),
                       fold_tip_x_m=float(tp[0]), fold_tip_z_m=float(tp[1]))
        else:
            row.update(fold_mouth_x_m=np.nan, fold_mouth_z_m=np.nan, fold_tip_x_m=np.nan,
                       fold_tip_z_m=np.nan)
        row["photons"] = geo["photons"]
        frames.append(frame)
        truths.append(row)
    fold_threshold = folds.threshold if folds.built is not None else None
    for row in truths:
        row["fold_threshold_m"] = fold_threshold
    return np.stack(frames), truths, dt


def render_reference(result: FemResult, rng: np.random.Generator,
                     microscope: Microscope = MICROSCOPE, lever: Lever = LEVER, *,
                     n_frames: int = 2, gap_m: float = PRE_CONTACT_GAP_M
                     ) -> tuple[np.ndarray, list[dict]]:
    """Pre-contact reference frames: the substrate imaged before the probe touches it.

    The recording protocol, not the substrate's physics: before the approach the lab
    images the x-z section at the same focus and field of view, the probe ``gap_m``
    above the surface (fem's undeformed mesh, no load). The undeformed surface lies at
    the image row ``microscope.surface_row``, as in every frame of :func:`render_stack`
    (the image follows the probe in x only), so these frames give the analysis the
    level that fem's depth ``z_m`` is measured from
    (:func:`afmconfocal.confocal.reference_level`). Returns frames (n, z, x) and one
    truth row per frame (``far_field_z_m``: the undeformed surface, image z, m).
    """
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames!r}")
    if not (np.isfinite(gap_m) and gap_m > 0):
        raise ValueError(f"gap_m must be a positive number, got {gap_m!r}")
    snap = Snapshot(index=-1, time_s=0.0, x_m=0.0, z_m=-float(gap_m), label="pre-contact",
                    displacement=np.zeros_like(result.points))
    frames, rows = [], []
    for k in range(n_frames):
        frame, geo = render_frame(result, snap, 0.0, rng, microscope, lever)
        frames.append(frame)
        rows.append({"frame": k, "pre_contact": True, "gap_m": float(gap_m),
                     "far_field_z_m": geo["far_field_z_m"],
                     "center_x_m": float(geo["center"][0]),
                     "center_z_m": float(geo["center"][1]), "photons": geo["photons"]})
    return np.stack(frames), rows
