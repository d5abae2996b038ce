"""analyse_adhesion on real JPK files, checked against a plain-numpy computation.

How the values were checked by hand: for each file the test recomputes, with
numpy only on the loaded arrays, (1) the baseline as a straight line
(``np.polyfit``) through force vs height on the far half of the approach, (2)
the retract force minus that line, re-zeroed on the median of its last 3 %
(the detached tail carries a constant drag offset), (3) the pull-off force as
−min of that force, and (4) the work of separation as a trapezoid sum of
−min(F, 0) over the tip axis z = h + F/k, from the last F ≥ 0 → F < 0 crossing
before the minimum to the last point below −5σ (σ from the tail's point-to-
point differences). The package differs in details (baseline up to 80 % of the
contact index, the pull-off from a quartic through the smoothed minimum, the
crossing interpolated), hence the tolerances. Values (R = 8.5 µm assumed):

* ``fmt-jpk-fd_spot3-0192`` (strainGaugeHeight, k = 0.0435 N/m): hand
  F_ad = 0.440 nN, W_sep = 3.57e-17 J; package 0.434 nN (raw minimum 0.444 nN),
  3.69e-17 J: a short sharp adhesion spike.
* ``force-save-example`` (capacitiveSensorHeight, k = 0.0223 N/m): hand
  0.270 nN, 1.23e-15 J; package 0.279 nN, 1.31e-15 J (cell with tethers).
* ``fmt-jpk-cc_pr14-brain-2021.06.30`` (measuredHeight, k = 0.061 N/m, a pause
  between extend and retract): hand 7.343 nN, 9.58e-14 J; package 7.343 nN,
  9.58e-14 J; the probe detaches in the last 5 % of the 30 µm retract.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import afmconfocal
from afmconfocal.adhesion import HEIGHT_PRIORITY, analyse_adhesion

JPK = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "jpk"

# file, height channel, hand F_ad (N), hand W_sep (J), rel. tolerance F, rel. tolerance W_sep
CASES = [
    ("fmt-jpk-fd_spot3-0192.jpk-force", "strainGaugeHeight", 4.40e-10, 3.57e-17, 0.03, 0.06),
    ("force-save-example.jpk-force", "capacitiveSensorHeight", 2.70e-10, 1.23e-15, 0.05, 0.10),
    ("fmt-jpk-cc_pr14-brain-2021.06.30.jpk-force", "measuredHeight", 7.343e-9, 9.58e-14,
     0.01, 0.01),
]


def _hand(curve) -> tuple[float, float]:
    """Pull-off force (N) and work of separation (J) with plain numpy."""
    k = curve.spring_constant
    app, ret = curve.segments_of("extend")[0], curve.segments_of("retract")[0]
    name = next(n for n in HEIGHT_PRIORITY if n in app.channel_names and n in ret.channel_names)
    ha, fa = app.channels[name], app.channels["vDeflection"]
    hr, fr = ret.channels[name], ret.channels["vDeflection"]
    half = len(ha) // 2
    line = np.polyfit(ha[:half], fa[:half], 1)
    f = fr - np.polyval(line, hr)
    f = f - np.median(f[-int(0.03 * len(f)):])
    i = int(np.argmin(f))
    f_ad = -float(f[i])
    tail = f[-len(f) // 10:]
    sigma = 1.4826 * np.median(np.abs(np.diff(tail))) / np.sqrt(2)
    j = int(np.flatnonzero((f[:i] >= 0) & (f[1:i + 1] < 0))[-1])
    last = i + int(np.flatnonzero(f[i:] < -5 * sigma)[-1])
    z = hr + f / k
    neg = np.minimum(f[j:last + 1], 0.0)
    w_sep = -float(np.sum(0.5 * (neg[1:] + neg[:-1]) * np.diff(z[j:last + 1])))
    return f_ad, w_sep


@pytest.mark.parametrize("name, channel, f_hand, w_hand, tol_f, tol_w", CASES,
                         ids=[c[0] for c in CASES])
def test_real_retract_pull_off_and_work_of_separation(name, channel, f_hand, w_hand, tol_f,
                                                      tol_w):
    path = JPK / name
    if not path.is_file():
        pytest.skip(f"real JPK file not available: {path} is absent")
    curve = afmconfocal.load(path)[0]
    r = analyse_adhesion(curve, radius=8.5e-6)
    f_np, w_np = _hand(curve)
    # the numpy recomputation reproduces the values written in the docstring
    assert f_np == pytest.approx(f_hand, rel=0.01)
    assert w_np == pytest.approx(w_hand, rel=0.01)
    assert r.height_channel == channel
    assert "pull_off_not_reached" not in r.flags and "no_contact" not in r.flags
    assert not r.W_ad_is_lower_bound
    assert r.pull_off_force_N == pytest.approx(f_np, rel=tol_f)
    assert r.pull_off_force_raw_N == pytest.approx(f_np, rel=tol_f)
    assert r.work_of_separation_J == pytest.approx(w_np, rel=tol_w)
    assert r.W_ad_J_m2 == pytest.approx(2 * r.pull_off_force_N / (3 * np.pi * 8.5e-6))
    assert r.spring_constant_N_m == curve.spring_constant
    row = r.as_row()
    assert row["F_pull_off_N"] == r.pull_off_force_N and isinstance(row["flags"], str)


def test_real_file_without_spring_constant_is_a_clear_error():
    path = JPK / "fmt-jpk-fd_single-modified_2023.jpk-force"
    if not path.is_file():
        pytest.skip(f"real JPK file not available: {path} is absent")
    curve = afmconfocal.load(path)[0]
    assert curve.spring_constant is None
    with pytest.raises(ValueError, match="spring constant missing"):
        analyse_adhesion(curve, radius=8.5e-6)
    # with an override the force comes from the distance slot × k; this curve's approach
    # stays flat (−2.2 nN ± noise over its 40 µm): a real no-contact curve
    r = analyse_adhesion(curve, radius=8.5e-6, spring_constant=0.05)
    assert r.spring_constant_N_m == 0.05
    assert r.flags == ("no_contact",) and np.isnan(r.W_ad_J_m2)
