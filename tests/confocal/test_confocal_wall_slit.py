"""Slits closed along the probe's wall (afmconfocal.confocal.wall_slit): a bump of the
sphere's dark outline, on frames drawn here with a known slit length, and the stack
rule that keeps a wall slit only where it persists (pipeline.apply_wall_slits)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from afmconfocal.confocal.folds import FoldResult
from afmconfocal.confocal.frames import FrameResult
from afmconfocal.confocal.pipeline import apply_wall_slits
from afmconfocal.confocal.wall_slit import detect_wall_slit, edge_excess

DX, DZ = 0.2e-6, 0.33e-6          # column spacing, actual row spacing (m)
R, XC, ZC = 8.5e-6, 25e-6, 4e-6   # sphere (frame coordinates, z down)
DEPTH = 3.4e-6                    # bottom below the free surface


def frame(slit: tuple[float, float] | None, *, thick_m: float = 0.45e-6, snr: float = 8.0,
          rng: np.random.Generator | None = None) -> np.ndarray:
    """Normalised frame: PDMS (1) below a flat surface, the sphere pressed into it and
    dark (0), the PDMS in contact with it up to 60° from the bottom; ``slit`` (angles from
    the bottom, degrees, on +x): a dark band ``thick_m`` beyond the sphere (flap and
    slit); Gaussian PSF σ 0.13 µm lateral, 0.67 µm axial; Gaussian noise 1/snr."""
    ss = 4
    x = (np.arange(256 * ss) + 0.5) / ss * DX - 0.5 * DX
    z = (np.arange(64 * ss) + 0.5) / ss * DZ - 0.5 * DZ
    X, Z = np.meshgrid(x, z)
    z_surf = ZC + R - DEPTH
    r = np.hypot(X - XC, Z - ZC)
    th = np.degrees(np.arctan2(np.abs(X - XC), Z - ZC))
    img = (Z > z_surf).astype(float)
    img[r < R] = 0.0
    # air gap above the contact line (60° from the bottom)
    img[(th > 60) & (r < R + 1.5e-6) & (Z < ZC + R * np.cos(np.radians(60)) + 0.1e-6)] = 0.0
    if slit is not None:
        a0, a1 = slit
        img[(X > XC) & (th >= a0) & (th <= a1) & (r < R + thick_m)] = 0.0
    img = gaussian_filter(img, (0.67e-6 / (DZ / ss), 0.13e-6 / (DX / ss)))
    img = img.reshape(64, ss, 256, ss).mean(axis=(1, 3))
    if rng is not None:
        img = img + rng.standard_normal(img.shape) / snr
    return gaussian_filter(img, 1.0)   # the analysis's 1-px smoothing


def test_edge_excess_follows_the_sphere_and_the_slit():
    ang, e = edge_excess(frame((30.0, 42.0)), DX, DZ, (XC, ZC, R), 1)
    base = np.median(e[ang <= 15])
    assert abs(base) < 0.15e-6                  # the outline is the sphere's
    inside = (ang >= 33) & (ang <= 39)
    assert np.all(e[inside] - base > 0.25e-6)   # 0.45 µm band, blurred
    assert np.all(np.abs(e[(ang > 5) & (ang < 24)] - base) < 0.1e-6)


@pytest.mark.parametrize("a0, a1", [(30.0, 40.0), (28.0, 45.0)])
def test_wall_slit_length_from_the_bump(a0, a1):
    """Arc lengths 1.48 and 2.52 µm, noise-free and at SNR 8 (10 seeds): found, length
    within 0.35 µm noise-free, median error below 0.4 µm with noise (0.20 and 0.35 µm
    measured; the bump's half-height width less the blur along the wall, on a 1° grid
    of 0.15 µm)."""
    length = np.radians(a1 - a0) * R
    f = detect_wall_slit(frame((a0, a1)), DX, DZ, (XC, ZC, R), 1)
    assert f.detected and f.kind == "wall"
    assert f.length_m == pytest.approx(length, abs=0.35e-6)
    # mouth towards the contact line, tip towards the bottom
    assert f.mouth_z_m < f.tip_z_m and f.mouth_x_m > f.tip_x_m > XC
    rng = np.random.default_rng(3)
    got = [detect_wall_slit(frame((a0, a1), rng=rng), DX, DZ, (XC, ZC, R), 1)
           for _ in range(10)]
    assert sum(g.detected for g in got) >= 9
    err = [abs(g.length_m - length) for g in got if g.detected]
    assert np.median(err) < 0.4e-6


def test_no_wall_slit_without_a_bump():
    """No slit: nothing on either side, noise-free and in 20 noisy frames at SNR 8 (the
    contact line's monotonic rise into the air is no bump); a slit on +x is not on −x."""
    assert not detect_wall_slit(frame(None), DX, DZ, (XC, ZC, R), 1).detected
    rng = np.random.default_rng(4)
    n = sum(detect_wall_slit(frame(None, rng=rng), DX, DZ, (XC, ZC, R), s).detected
            for _ in range(20) for s in (1, -1))
    assert n <= 1
    assert not detect_wall_slit(frame((30.0, 42.0)), DX, DZ, (XC, ZC, R), -1).detected
    # a band thinner than the threshold (0.15 µm: less than a flap and a skin) is no slit
    assert not detect_wall_slit(frame((30.0, 42.0), thick_m=0.15e-6), DX, DZ, (XC, ZC, R),
                                1).detected


def _fr(i: int, wall_plus: bool = False, wall_minus: bool = False, line: bool = False
        ) -> FrameResult:
    w = FoldResult(True, 1.5e-6, kind="wall", score=2.0, longest_m=1.5e-6)
    return FrameResult(i, fold=FoldResult(True, 2e-6, score=5.0) if line else FoldResult(),
                       wall_slits=(w if wall_plus else FoldResult(),
                                   w if wall_minus else FoldResult()))


def test_wall_slits_kept_where_they_persist_on_the_leading_side():
    res = [_fr(0, wall_plus=True), _fr(1), _fr(2, wall_plus=True), _fr(3, wall_plus=True),
           _fr(4, line=True), _fr(5, wall_plus=True, line=True), _fr(6, wall_plus=True),
           _fr(7, wall_minus=True), _fr(8, wall_minus=True)]
    out = apply_wall_slits(res, 1)
    kinds = [r.fold.kind if r.fold.detected else "" for r in out]
    # 0: alone; 2-3: a pair; 4-5: the dark line wins; 6: next to a line fold; 7-8: −x
    assert kinds == ["", "", "wall", "wall", "line", "line", "wall", "", ""]
    assert out[2].fold_side == "lead"
    # +x has more evidence (5 candidates against 2), whatever lead_sign says
    back = apply_wall_slits(res, -1)
    assert [r.fold.kind if r.fold.detected else "" for r in back] == kinds
    assert apply_wall_slits([_fr(0, wall_plus=True)], 1)[0].fold.detected is False
    # frames are not changed in place
    assert dataclasses.replace(res[2]).fold.detected is False


def test_wall_slit_side_from_the_fold_evidence():
    """The side with more fold evidence (dark-line mouths on it, wall-slit candidates on
    it) is taken whatever ``lead_sign`` says (the centre's drift is noise on a
    stage-scanned stack); a tie leaves it to ``lead_sign``."""
    line = FoldResult(True, 2e-6, mouth_x_m=20e-6, mouth_z_m=5e-6, score=5.0)
    w = FoldResult(True, 1.5e-6, kind="wall", score=2.0, longest_m=1.5e-6)
    res = [FrameResult(0, center_x_m=25e-6, fold=line),
           FrameResult(1, center_x_m=25e-6, fold=line),
           FrameResult(2, center_x_m=25e-6, wall_slits=(FoldResult(), w)),
           FrameResult(3, center_x_m=25e-6, wall_slits=(w, w))]
    out = apply_wall_slits(res, 1)          # −x: 2 mouths + 2 candidates against 1
    assert out[2].fold.kind == "wall" and out[3].fold.kind == "wall"
    plus = [FrameResult(i, center_x_m=25e-6, wall_slits=(w, FoldResult())) for i in range(3)]
    plus.append(FrameResult(3, center_x_m=25e-6, fold=line))   # one mouth on −x
    out = apply_wall_slits(plus, -1)        # +x: 3 candidates against 1 mouth
    assert [r.fold.kind for r in out] == ["wall", "wall", "wall", "line"]
    assert out[0].fold_side == "trail"      # lead_sign −1 means −x leads: +x trails
    # a leading side given by the caller is kept
    kept = apply_wall_slits(plus, -1, vote=False)
    assert [r.fold.kind if r.fold.detected else "" for r in kept] == ["", "", "", "line"]
    tie = [FrameResult(0, wall_slits=(w, w)), FrameResult(1, wall_slits=(w, w))]
    assert all(r.fold.detected for r in apply_wall_slits(tie, -1))
    assert apply_wall_slits(tie, -1)[0].fold is w


def test_wall_slit_length_is_not_quantised_by_the_angle_grid():
    """Band arcs from 1.48 to 2.00 µm in steps of 0.25° (0.037 µm), noise-free: the length
    follows the arc (the half-height crossings interpolated between the 1° samples, which
    are 0.15 µm of wall apart): at least 12 distinct lengths of 15 (15 measured), slope
    within 20 % of 1 against the arc (0.95), residual from the straight line below 0.05 µm
    (0.035 µm; on the bare 1° grid the lengths took 4 values, residual 0.096 µm)."""
    a1 = 40.0 + np.arange(15) * 0.25
    arcs = np.radians(a1 - 30.0) * R
    got = np.array([detect_wall_slit(frame((30.0, b)), DX, DZ, (XC, ZC, R), 1).length_m
                    for b in a1])
    assert np.isfinite(got).all()
    assert np.unique(np.round(got, 10)).size >= 12
    slope, icpt = np.polyfit(arcs, got, 1)
    assert slope == pytest.approx(1.0, rel=0.2)
    assert np.abs(got - (icpt + slope * arcs)).max() < 0.05e-6
