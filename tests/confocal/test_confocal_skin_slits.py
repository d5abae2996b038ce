"""Fold size with an unlabelled skin (issue 21): closed slits drawn here with known length.

Each frame: PDMS (dyed) below a flat free surface, the dark sphere pressed 3.4 µm into it,
and straight closed slits of known length. The dye is bound in the network but not
within ``SKIN`` of any face (air, sphere, or the slit's two faces in contact): the exact
distance transform of the PDMS on a 4× supersampled grid, so a closed slit is a dye-free
band of two skins that ends one skin beyond the slit's tip (a half disk). Then the
microscope: Gaussian PSF (σ 0.124 µm lateral, 0.41 µm nominal axial, × 1.642 actual),
pixel integration (0.2 µm, 0.2 µm nominal z), Poisson noise at the stated SNR.

What is asserted (the analytic truth is the slit's length):

* with the skin stated (``skin_thickness_m``) a slit opening at the leading contact line
  (fem's geometry) is sized within 0.15 µm noise-free and within 0.4 µm at SNR 8
  (median within 0.2 µm); the cusp model (no skin) puts the end at the band's end,
  0.2-0.45 µm beyond the tip;
* a slit opening in the free surface away from the probe comes out 0.1-0.5 µm short:
  the mouth is placed where the column surface dips, on the band's outer flank
  (a known bias, stated in docs/notes/confocal-fem.md, session 13);
* the stack rules: a line continued up the wall by its wall slit
  (:func:`~afmconfocal.confocal.pipeline.wall_extension`), and a line no neighbouring
  frame shows is dropped (``isolated_fold``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.ndimage import distance_transform_edt, gaussian_filter

from afmconfocal.confocal import analyse_record
from afmconfocal.confocal.folds import FoldResult
from afmconfocal.confocal.frames import FrameResult, analyse_frame
from afmconfocal.confocal.pipeline import apply_wall_slits, wall_extension
from afmconfocal.io.stack import Stack

DX, DZN, F = 0.2e-6, 0.2e-6, 1.642      # column spacing, nominal z step, axial scale
DZ = DZN * F
NX, NZ = 256, 96
R, XC, SURF = 8.5e-6, 25.6e-6, 8e-6   # sphere radius, centre x, free surface z (down)
DEPTH = 3.4e-6
SKIN = 0.2e-6


def frame(slits: list[tuple[float, float, float]], *, snr: float | None = None,
          seed: int = 0, ss: int = 4, dye_only: bool = False) -> np.ndarray:
    """Raw frame (z, x); ``slits``: (mouth x beyond the centre, angle from the vertical
    towards the sphere (degrees), length), all m, on the +x side. The mouth is on the
    PDMS surface at that x (the sphere inside the contact, else the free surface).
    ``dye_only``: the supersampled dye mask instead (pixel ``(i, j)`` at
    ``((j + 0.5) / ss − 0.5) · DX``, ``((i + 0.5) / ss − 0.5) · DZ``)."""
    hx, hz = DX / ss, DZ / ss
    x = (np.arange(NX * ss) + 0.5) * hx - 0.5 * DX
    z = (np.arange(NZ * ss) + 0.5) * hz - 0.5 * DZ
    X, Z = np.meshgrid(x, z)
    zc = SURF + DEPTH - R
    pdms = (Z > SURF) & (np.hypot(X - XC, Z - zc) >= R)
    cut = np.zeros_like(pdms)
    for mx_rel, ang, length in slits:
        mx = XC + mx_rel
        mz = max(SURF, zc + np.sqrt(max(R * R - mx_rel * mx_rel, 0.0)))
        th = np.radians(ang)
        t = np.arange(0.0, length, min(hx, hz) / 3)
        i = np.rint((mz + t * np.cos(th) + 0.5 * DZ) / hz - 0.5).astype(int)
        j = np.rint((mx - t * np.sin(th) + 0.5 * DX) / hx - 0.5).astype(int)
        cut[i, j] = True                        # the slit's faces, in contact
    solid = pdms & ~cut
    dye = solid & (distance_transform_edt(solid, sampling=(hz, hx)) > SKIN)
    if dye_only:
        return dye
    img = gaussian_filter(dye.astype(float), (0.41e-6 * F / hz, 0.124e-6 / hx), mode="nearest")
    img = img.reshape(NZ, ss, NX, ss).mean(axis=(1, 3))
    if snr is None:
        counts = 4000.0 * img + 100.0
    else:
        rng = np.random.default_rng(seed)
        counts = rng.poisson(snr * snr * img + 1.0) + 100.0
    return np.clip(np.rint(counts), 0, 65535).astype(np.uint16)


def _size(img: np.ndarray, skin: float) -> FoldResult:
    r = analyse_frame(img, 0, dx_m=DX, dz_m=DZN, axial_scale=F, radius_m=R,
                      reference_z_m=SURF, skin_thickness_m=skin)
    return r.fold


def test_the_drawn_slit_is_a_band_of_two_skins():
    """The analytic object: across a vertical 2 µm slit in the free surface the dye-free
    band is two skins wide (to a subpixel: 0.05 µm), it ends one skin below the tip, and
    the free surface's skin is one skin thick."""
    ss = 4
    dye = frame([(9e-6, 0.0, 2e-6)], dye_only=True, ss=ss)
    hx, hz = DX / ss, DZ / ss
    j = lambda x: int(round((x + 0.5 * DX) / hx - 0.5))  # noqa: E731
    i = lambda z: int(round((z + 0.5 * DZ) / hz - 0.5))  # noqa: E731
    xm = XC + 9e-6
    across = dye[i(SURF + 1e-6), j(xm - 1e-6): j(xm + 1e-6) + 1]
    assert (~across).sum() * hx == pytest.approx(2 * SKIN, abs=hx + 1e-12)
    along = dye[i(SURF): i(SURF + 4e-6), j(xm)]
    first = np.argmax(along[i(SURF + 2e-6) - i(SURF):]) * hz + 2e-6   # dye again below
    assert first == pytest.approx(2e-6 + SKIN, abs=hz)
    col = dye[:, j(XC + 15e-6)]
    assert np.argmax(col) * hz + 0.5 * hz - 0.5 * DZ == pytest.approx(SURF + SKIN, abs=hz)


@pytest.mark.parametrize("length", [1.5e-6, 2.0e-6, 3.0e-6])
def test_slit_at_the_contact_line_sized_with_the_skin(length):
    """A slit opening at the leading contact line, 10° towards the sphere (fem's single
    slits): within 0.15 µm noise-free with the skin model (−0.07-+0.02 µm measured); the
    cusp model ends the line 0.2-0.45 µm further (0.25-0.30 µm measured)."""
    img = frame([(7.0e-6, 10.0, length)])
    skin, cusp = _size(img, SKIN), _size(img, 0.0)
    assert skin.detected and cusp.detected and skin.kind == "line"
    assert skin.length_m == pytest.approx(length, abs=0.15e-6)
    assert 0.2e-6 <= cusp.length_m - skin.length_m <= 0.45e-6
    # the mouth at the slit's mouth (x within 0.4 µm, z within 0.3 µm)
    mz = max(SURF, SURF + DEPTH - R + np.sqrt(R * R - 49e-12))
    assert skin.mouth_x_m == pytest.approx(XC + 7.0e-6, abs=0.4e-6)
    assert skin.mouth_z_m == pytest.approx(mz, abs=0.3e-6)


def test_slit_at_the_contact_line_at_snr8():
    """Same geometry, 2 µm, SNR 8, 6 noise seeds: all found, every size within 0.4 µm,
    median error within 0.2 µm (+0.13 µm measured; the cusp model's median +0.43 µm)."""
    err = []
    for seed in range(6):
        f = _size(frame([(7.0e-6, 10.0, 2e-6)], snr=8, seed=seed), SKIN)
        assert f.detected
        err.append(f.length_m - 2e-6)
    err = np.array(err)
    assert np.abs(err).max() <= 0.4e-6
    assert abs(np.median(err)) <= 0.2e-6


@pytest.mark.parametrize("angle", [0.0, 20.0])
def test_slit_in_the_free_surface_comes_out_short(angle):
    """Hard case: a slit opening in the free surface 9 µm from the probe's axis. The mouth
    is placed where the column surface dips by 0.35 µm, on the dark band's outer flank
    (0.15-0.5 µm beyond the slit), so the axis tilts and the line comes out 0.1-0.5 µm
    short with the skin model (−0.27-−0.38 µm measured noise-free); stated, not hidden."""
    for length in (1.5e-6, 3.0e-6):
        f = _size(frame([(9.0e-6, angle, length)]), SKIN)
        assert f.detected
        assert -0.5e-6 <= f.length_m - length <= -0.1e-6


def test_skin_thickness_is_validated():
    img = frame([(7.0e-6, 10.0, 2e-6)])
    st = Stack(frames=img[None], pixel_size_x_m=DX, pixel_size_z_m=DZN,
               frame_times_s=np.zeros(1))
    for bad in (-0.1e-6, float("nan"), 5e-6):
        with pytest.raises(ValueError, match="skin_thickness_m"):
            analyse_record(st, radius=R, axial_scale=F, reference=SURF, skin_thickness_m=bad)
    a = analyse_record(st, radius=R, axial_scale=F, reference=SURF, skin_thickness_m=SKIN)
    b = analyse_record(st, radius=R, axial_scale=F, reference=SURF)
    # the stated skin shortens the line by about the cusp model's overshoot
    assert 0.2e-6 <= b.table.fold_size_m[0] - a.table.fold_size_m[0] <= 0.45e-6


def _wall_point(angle_deg: float, r: float) -> tuple[float, float]:
    t = np.radians(angle_deg)
    return XC + r * np.sin(t), 0.0 + r * np.cos(t)


def test_wall_extension_adds_the_arc_beyond_the_lines_mouth():
    """Sphere centre (XC, 0): a line leaving the wall at 38° and a wall slit from 30° to
    54°: the fold is the line plus the wall's arc from 38° to 54° (R · 16°)."""
    mx, mz = _wall_point(38.0, R)
    tx, tz = _wall_point(32.0, R + 1.0e-6)
    line = FoldResult(True, 1.4e-6, mx, mz, tx, tz, -10.0, 0.3, 10.0, longest_m=1.4e-6)
    wm, wt = _wall_point(54.0, R + 0.5e-6), _wall_point(30.0, R + 0.5e-6)
    wall = FoldResult(True, 3.4e-6, *wm, *wt, -40.0, 0.6e-6, 3.0, "wall", longest_m=3.4e-6)
    out = wall_extension(line, wall, XC, 0.0, R, 1)
    assert out.kind == "line+wall" and out.n_branches == 2
    assert out.length_m == pytest.approx(1.4e-6 + R * np.radians(16.0), rel=1e-9)
    assert (out.mouth_x_m, out.mouth_z_m) == (wall.mouth_x_m, wall.mouth_z_m)
    assert out.longest_m == line.longest_m
    # the wall slit on the other side, a line on the other side, a wall slit that ends
    # below the line's mouth, or starts above it (not the same slit): unchanged
    assert wall_extension(line, wall, XC, 0.0, R, -1) == line
    lo = dataclasses.replace(wall, mouth_x_m=_wall_point(36.0, R)[0],
                             mouth_z_m=_wall_point(36.0, R)[1])
    assert wall_extension(line, lo, XC, 0.0, R, 1) == line
    hi = dataclasses.replace(wall, tip_x_m=_wall_point(42.0, R)[0],
                             tip_z_m=_wall_point(42.0, R)[1])
    assert wall_extension(line, hi, XC, 0.0, R, 1) == line
    assert wall_extension(line, FoldResult(), XC, 0.0, R, 1) == line


def _frame_result(i: int, line: bool, wall: bool = False) -> FrameResult:
    mx, mz = _wall_point(38.0, R)
    f = FoldResult(True, 1.4e-6, mx, mz, mx - 0.3e-6, mz + 1.4e-6, -10.0, 0.3, 10.0,
                   longest_m=1.4e-6) if line else FoldResult()
    wm, wt = _wall_point(50.0, R + 0.5e-6), _wall_point(40.0, R + 0.5e-6)
    w = FoldResult(True, 1.5e-6, *wm, *wt, -40.0, 0.5e-6, 3.0, "wall",
                   longest_m=1.5e-6) if wall else FoldResult()
    return FrameResult(i, center_x_m=XC, center_z_m=0.0, radius_m=R, fold=f,
                       fold_side="lead" if line else "", wall_slits=(w, FoldResult()))


def test_a_line_no_neighbour_shows_is_dropped():
    """Five frames, a line in frame 2 only: dropped and flagged; with a line in frame 3
    too, or a wall-slit candidate in frame 1, both kept; stacks of one or two frames keep
    their lines (nothing to compare with)."""
    res = apply_wall_slits([_frame_result(i, i == 2) for i in range(5)], 1)
    assert not any(r.fold.detected for r in res)
    assert "isolated_fold" in res[2].flags
    res = apply_wall_slits([_frame_result(i, i in (2, 3)) for i in range(5)], 1)
    assert [r.fold.detected for r in res] == [False, False, True, True, False]
    res = apply_wall_slits([_frame_result(i, i == 2, wall=i == 1) for i in range(5)], 1)
    assert res[2].fold.detected and res[1].fold.kind == "wall"
    assert apply_wall_slits([_frame_result(0, True)], 1)[0].fold.detected
    two = apply_wall_slits([_frame_result(0, True), _frame_result(1, False)], 1)
    assert two[0].fold.detected
    off = apply_wall_slits([_frame_result(i, i == 2) for i in range(5)], 1, persist_lines=False)
    assert off[2].fold.detected


# --- multi-slit folds (a Λ: two slits from one mouth) -------------------------------------

LAMBDA = [(7.0e-6, 10.0, 2e-6), (7.0e-6, -30.0, 2e-6)]   # truth: 4 µm of closed slit


def _lambda_sizes(seeds=range(6)) -> tuple[np.ndarray, np.ndarray]:
    sizes, branches = [], []
    for seed in seeds:
        r = analyse_frame(frame(LAMBDA, snr=8, seed=seed), 0, dx_m=DX, dz_m=DZN,
                          axial_scale=F, radius_m=R, reference_z_m=SURF,
                          skin_thickness_m=SKIN)
        f = r.fold
        sizes.append(f.length_m if f.detected else np.nan)
        branches.append(f.n_branches if f.detected else 0)
    return np.array(sizes), np.array(branches)


def test_the_drawn_lambda_is_two_bands():
    """The analytic Λ: two bands of two skins from one mouth, parting by 0.7 µm one µm
    below it (so a line filter of 0.3 µm sees two valleys that flatten each other)."""
    ss = 4
    dye = frame(LAMBDA, dye_only=True, ss=ss)
    hx, hz = DX / ss, DZ / ss
    i = int(round((SURF + 1.5e-6 * np.cos(np.radians(10)) + 0.5 * DZ) / hz - 0.5))
    row = ~dye[i]
    xs = (np.arange(row.size) + 0.5) * hx - 0.5 * DX - XC
    dark = xs[row & (xs > 6e-6) & (xs < 9e-6)]   # beyond the sphere (5.6 µm here)
    # two dark runs, each about two skins wide, ~1 µm apart at 1.5 µm below the mouth
    gaps = np.flatnonzero(np.diff(dark) > 1.5 * hx)
    assert gaps.size == 1
    left, right = dark[: gaps[0] + 1], dark[gaps[0] + 1:]
    for run in (left, right):
        assert np.ptp(run) + hx == pytest.approx(2 * SKIN / np.cos(np.radians(20)), abs=0.12e-6)
    assert 0.7e-6 <= right.mean() - left.mean() <= 1.3e-6


def test_lambda_second_slit_from_the_low_level_mask(monkeypatch):
    """A Λ of two 2 µm slits at SNR 8 (6 seeds): found in every seed; with the other
    slits taken from the low-level mask (``weak_branches``, the default) the size is
    closer to the 4 µm truth than the strongest slit alone, in the median by ≥ 0.5 µm
    (measured below), and no seed is longer than the truth by more than 0.5 µm."""
    from afmconfocal.confocal import folds

    on, nb = _lambda_sizes()
    monkeypatch.setitem(folds.detect_fold.__kwdefaults__, "weak_branches", False)
    off, _ = _lambda_sizes()
    assert np.isfinite(on).all() and np.isfinite(off).all()
    err_on, err_off = np.abs(on - 4e-6), np.abs(off - 4e-6)
    assert np.median(err_off) - np.median(err_on) >= 0.5e-6
    assert (on - 4e-6).max() <= 0.5e-6
    assert (nb >= 2).sum() >= 3


@pytest.mark.xfail(strict=True, reason="issue 21: a Λ's weaker slit is often not seen and "
                   "the mouth is misplaced by the second slit's dip (docs/notes/confocal-fem.md, "
                   "session 13 part 2)")
def test_lambda_sized_within_0p3um():
    on, _ = _lambda_sizes(seeds=range(10))
    assert (np.abs(on - 4e-6) <= 0.3e-6).mean() >= 0.9


def test_weak_branches_add_nothing_to_single_slits():
    """Hard case for the rule: single slits (2 and 3 µm at the contact line, free-surface
    slits) at SNR 8, 6 seeds each: noise ridges near the mouth must not be summed in."""
    for slit in ((7.0e-6, 10.0, 2e-6), (7.0e-6, 10.0, 3e-6), (9.0e-6, 0.0, 2e-6)):
        for seed in range(6):
            f = _size(frame([slit], snr=8, seed=seed), SKIN)
            assert f.detected
            assert f.n_branches == 1, (slit, seed, f.length_m)


def _band_profile(L: float, cap: float, sigma: float, level: float, amp: float = 0.5,
                  step: float = 0.25, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Deficit along a closed slit drawn independently of the fit: the two skins' band
    (1 to the tip ``L``, the half disk's chord ``sqrt(1 − (u/cap)²)`` over ``cap``, 0
    beyond), blurred along the line by a Gaussian of ``sigma``, times ``amp``, over a
    PDMS deficit ``level``; all in px, sampled every ``step`` from the mouth."""
    fine = np.arange(-20.0, 60.0, 0.01)
    u = fine - L
    f = np.where(u <= 0, 1.0, np.sqrt(np.clip(1.0 - (u / cap) ** 2, 0.0, None)))
    k = np.arange(-5 * sigma, 5 * sigma + 0.01, 0.01)
    g = np.exp(-0.5 * (k / sigma) ** 2)
    blurred = np.convolve(f, g / g.sum(), "same")
    s = np.arange(n) * step
    return s, level + amp * np.interp(s, fine, blurred)


@pytest.mark.parametrize("L_px", [6.0, 9.0, 14.0])
def test_slit_end_above_the_local_pdms_level(L_px):
    """The skin model's end fit with the PDMS's own deficit level beyond the slit's end
    (0.07 of the plateau along fem's slits, docs/notes/confocal-fem.md, session 14):
    measured 3-6 σ beyond the band and taken off, the end is within 0.1 px of the drawn
    tip noise-free (0.00 px measured) and within 0.3 px with noise of sd 0.04 of the plateau
    per sample (median of 20); fitted as zero it lands 0.9-1.6 px (0.18-0.32 µm) beyond
    the tip noise-free, the bias seen on fem's single slits."""
    from afmconfocal.confocal.folds import _cusp_end

    cap, sigma = 1.0, 3.85                       # 0.2 µm skin, 0.77 µm blur (fem, 30°)
    s, prof = _band_profile(L_px, cap, sigma, level=0.07)
    guess = L_px + 0.5
    with_level = _cusp_end(s, prof, sigma, guess, 2.5, 1.25, cap, local_level=True)
    without = _cusp_end(s, prof, sigma, guess, 2.5, 1.25, cap, local_level=False)
    assert with_level == pytest.approx(L_px, abs=0.1)
    assert without - L_px > 0.8
    # zero level: the two fits agree (nothing to take off)
    s0, prof0 = _band_profile(L_px, cap, sigma, level=0.0)
    a = _cusp_end(s0, prof0, sigma, guess, 2.5, 1.25, cap, local_level=True)
    b = _cusp_end(s0, prof0, sigma, guess, 2.5, 1.25, cap, local_level=False)
    assert a == pytest.approx(L_px, abs=0.1) and b == pytest.approx(L_px, abs=0.1)
    rng = np.random.default_rng(int(L_px))
    noisy = [_cusp_end(s, prof + rng.normal(0.0, 0.04, s.size), sigma, guess, 2.5, 1.25, cap,
                       local_level=True) for _ in range(20)]
    assert abs(np.median(noisy) - L_px) < 0.3
