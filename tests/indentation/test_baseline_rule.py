"""The vectorised baseline / contact rule equals the adhesion package's helpers, curve by curve."""

from __future__ import annotations

import numpy as np
import pytest

import afmconfocal
from afmconfocal.adhesion.baseline import correct_force_slope, fit_baseline, robust_noise
from afmconfocal.adhesion.contact import find_contact
from afmconfocal.indentation import approach_arrays
from afmconfocal.indentation.fit import _baselines
from afmconfocal.synth.indentation_curves import approach_curve


def _reference(h, f, sigma=5.0):
    """The two-pass rule of afmconfocal.adhesion.analysis with the adhesion helpers."""
    n1 = max(int(0.3 * h.size), 3)
    base = fit_baseline(h[:n1], f[:n1])
    noise = base.noise_N if base.noise_N > 0 else robust_noise(np.diff(f)) / np.sqrt(2)
    ic = find_contact(correct_force_slope(h, f, base), threshold_N=sigma * max(noise, 1e-15))
    if ic is not None:
        n2 = int(0.8 * ic)
        base = (fit_baseline(h[:n2], f[:n2]) if n2 >= 20
                else fit_baseline(h[: max(ic, 1)], f[: max(ic, 1)], tilt=False))
        noise = base.noise_N if base.noise_N > 0 else noise
    ic = find_contact(correct_force_slope(h, f, base), threshold_N=sigma * max(noise, 1e-15))
    return base, noise, ic


def _check(hs, fs):
    m = max(h.size for h in hs)
    H = np.full((len(hs), m), np.nan)
    F = np.full((len(hs), m), np.nan)
    valid = np.zeros((len(hs), m), bool)
    for i, (h, f) in enumerate(zip(hs, fs, strict=True)):
        H[i, : h.size], F[i, : f.size], valid[i, : h.size] = h, f, True
    slope, off, ref, noise, ic, _, _ = _baselines(H, F, valid, 5.0)
    for i, (h, f) in enumerate(zip(hs, fs, strict=True)):
        base, nz, ic_ref = _reference(h, f)
        assert (ic[i] if ic[i] >= 0 else None) == ic_ref
        x = h[:: max(1, h.size // 7)]
        np.testing.assert_allclose(off[i] + slope[i] * (x - ref[i]), base(x), rtol=1e-9,
                                   atol=1e-9 * max(abs(base.offset_N), 1e-12))
        assert noise[i] == pytest.approx(nz, rel=1e-9)


def test_synthetic_curves_of_different_lengths():
    rng = np.random.default_rng(8)
    cs = [approach_curve(rng, E=e, radius=5e-6, points=n, tilt_N_per_m=t, offset_N=o)
          for e, n, t, o in ((5e3, 400, 0.0, 0.0), (2e4, 1000, 3e-4, 1e-9),
                             (8e3, 777, -2e-4, -5e-10))]
    noise_only = np.linspace(25e-6, 20e-6, 300)
    _check([c.height_m for c in cs] + [noise_only],
           [c.force_N for c in cs] + [1e-11 * rng.standard_normal(300)])


def test_real_files(jpk_dir):
    hs, fs = [], []
    for name in ("fmt-jpk-fd_spot3-0192.jpk-force", "force-save-example.jpk-force",
                 "fmt-jpk-fd_map2x2_extracted.jpk-force-map",
                 "fmt-jpk-fd_2020.02.07-16.29.05.036.jpk-qi-data"):
        with afmconfocal.load(jpk_dir / name) as curves:
            for c in curves:
                h, f, _, _ = approach_arrays(c)
                hs.append(h)
                fs.append(f)
    _check(hs, fs)
