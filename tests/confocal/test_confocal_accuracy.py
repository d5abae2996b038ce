"""Accuracy on independent random synthetic frames (SNR 8) against the ground truth.

Acceptance targets (issue 7): centre and depth within 0.05 µm, fold recall ≥ 95 % and
false positives ≤ 5 % for folds ≥ 1 µm, fold size within 0.3 µm. The acceptance numbers
are measured on larger sets by benchmarks/bench_confocal.py (docs/benchmarks.md). This
40-frame regression set asserts what holds on it: medians within the targets, depth and
centre z within 0.05 µm for 90 % of frames; the centre x is noise-limited at SNR 8
(sd ≈ 0.04 µm even at d = 3 µm, so its 90th percentile is ~0.06-0.07 µm: NOT within
0.05 µm per frame; the stack-level track is, docs/benchmarks.md). Fold sizes: 14 of the
16 detected folds ≥ 1 µm within 0.3 µm here (median 0.16 µm, max 0.37 µm); 94 % on
the benchmark's 150 frames.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from afmconfocal.confocal import analyse_frame
from afmconfocal.synth.confocal_render import Scene, render_frame
from afmconfocal.synth.confocal_stacks import random_states


@pytest.fixture(scope="module", params=["fast", "precise"])
def errors(request):
    scene = replace(Scene(), snr=8.0)
    rng = np.random.default_rng(11)
    rows = []
    for i, st in enumerate(random_states(40, 7)):
        img, tr = render_frame(scene, st, rng, 0)
        r = analyse_frame(img, i, dx_m=scene.dx_m, dz_m=scene.dz_m,
                          axial_scale=scene.axial_scale, radius_m=8.5e-6, mode=request.param)
        L = tr["fold"]["length_m"] if tr["fold"] else 0.0
        rows.append((r.center_x_m - tr["center_x_m"], r.center_z_m - tr["center_z_m"],
                     r.depth_m - tr["depth_m"], L, r.fold.detected,
                     r.fold.length_m - L if r.fold.detected else np.nan, tr["depth_m"]))
    return np.array(rows, float)


def test_sphere_centre_and_depth(errors) -> None:
    cx, cz, dd, depth = errors[:, 0], errors[:, 1], errors[:, 2], errors[:, 6]
    assert np.median(np.abs(cx)) < 0.05e-6
    assert np.median(np.abs(cz)) < 0.05e-6
    assert np.median(np.abs(dd)) < 0.05e-6
    assert np.percentile(np.abs(dd), 90) < 0.05e-6
    assert np.percentile(np.abs(cz), 90) < 0.05e-6
    deep = depth >= 2e-6                      # longer arcs: the centre x is better determined
    assert np.percentile(np.abs(cx[deep]), 90) < 0.08e-6
    assert np.max(np.abs(dd)) < 0.1e-6 and np.max(np.abs(cx)) < 0.3e-6


def test_fold_recall_false_positives_and_size(errors) -> None:
    L, det, dl = errors[:, 3], errors[:, 4] > 0, errors[:, 5]
    big, none = L >= 1e-6, L == 0
    assert big.sum() >= 10 and none.sum() >= 10
    assert det[big].mean() >= 0.9             # 16 of 17 here; ≥ 95 % on the benchmark sets
    assert det[none].mean() <= 0.05
    e = np.abs(dl[big & det])
    assert e.size == 16 and np.median(e) < 0.2e-6
    assert np.sum(e <= 0.3e-6) >= 14 and np.max(e) < 0.45e-6
