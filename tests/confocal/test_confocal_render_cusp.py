"""The synthetic fold ends in a cusp at the true tip (confocal_render, issue 7 fold size).

The truth's fold size is the centre-line length from the mouth to the tip; a self-contact
slit closes to zero width at its tip, so the rendered dark band narrows as
(distance from the tip / taper)^{3/2} and ends there (before: a round end half a band
width beyond the tip). Rendered here with a negligible PSF on 0.05 µm pixels, a
vertical 4 µm fold, no sphere.
"""

from __future__ import annotations

import numpy as np
import pytest

from afmconfocal.synth.confocal_render import FrameState, Scene, render_frame

DX = 0.05e-6


def _render(taper_m: float):
    sc = Scene(nx=200, nz=200, dx_m=DX, dz_m=DX, axial_scale=1.0, surface_z_m=2e-6,
               psf_sigma_x_m=1e-9, psf_sigma_z_m=1e-9, snr=200.0, read_noise_photons=0.0,
               background_photons=0.0, attenuation_m=1.0, bleach_tau_frames=1e9,
               fold_tip_taper_m=taper_m)
    st = FrameState(sphere=False, fold_length_m=4e-6, fold_mouth_x_m=5e-6, fold_angle_deg=0.0)
    img, truth = render_frame(sc, st, np.random.default_rng(0), 0)
    norm = (img.astype(float) - sc.offset_counts) / np.median(img[150:, 10] - sc.offset_counts)
    return norm, truth


def _row(tip_z: float, dz: float) -> int:
    return int(round((tip_z + dz) / DX))


def test_cusp_band_closes_at_the_true_tip() -> None:
    norm, truth = _render(0.25e-6)
    f = truth["fold"]
    assert f["length_m"] == pytest.approx(4e-6)
    assert f["tip_z_m"] - f["mouth_z_m"] == pytest.approx(4e-6)
    col = int(round(5e-6 / DX))
    tip = f["tip_z_m"]
    # dark (90 % contrast) along the line up to ~0.1 µm before the tip, nothing beyond it
    for dz in (-1.0e-6, -0.2e-6, -0.1e-6):
        assert norm[_row(tip, dz), col] == pytest.approx(0.1, abs=0.05)
    for dz in (0.05e-6, 0.1e-6, 0.2e-6):
        assert norm[_row(tip, dz), col] > 0.9
    # width: 0.5 µm (the band) 1 µm above the tip, 0.5 (0.1 / 0.25)^1.5 = 0.13 µm 0.1 µm above
    width = lambda dz: np.sum(norm[_row(tip, dz)] < 0.5) * DX  # noqa: E731
    assert width(-1.0e-6) == pytest.approx(0.5e-6, abs=0.06e-6)
    assert width(-0.1e-6) == pytest.approx(0.13e-6, abs=0.05e-6)


def test_round_end_without_taper_reaches_beyond_the_tip() -> None:
    norm, truth = _render(0.0)
    col = int(round(5e-6 / DX))
    tip = truth["fold"]["tip_z_m"]
    # the old band: its round end darkens up to half a width (0.25 µm) beyond the tip
    assert norm[_row(tip, 0.2e-6), col] == pytest.approx(0.1, abs=0.05)
    assert norm[_row(tip, 0.3e-6), col] > 0.9
