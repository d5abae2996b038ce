"""The one robust spread of the analyses against scipy's median absolute deviation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import median_abs_deviation

from afmconfocal.util.robust import robust_std


def test_robust_std_against_scipy_and_a_normal_sample() -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(2.0, 0.5, 200_001)
    x[:1000] = 1e6  # 0.5 % outliers barely move it
    ref = median_abs_deviation(x, scale="normal")  # scale 1/Φ⁻¹(3/4) = 1.482602…
    assert robust_std(x) == pytest.approx(ref, rel=2e-6)
    assert robust_std(x) == pytest.approx(0.5, rel=0.01)
    res = x[1000:] - 2.0
    ref0 = median_abs_deviation(res, center=lambda a, axis: 0.0, scale="normal")
    assert robust_std(res, 0.0) == pytest.approx(ref0, rel=2e-6)
    assert np.isnan(robust_std(np.array([])))
