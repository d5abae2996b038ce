"""Property tests: model invariants and noise-free recovery for random series."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from afmconfocal.rheology import FrequencySweep, PronySeries, fit_prony

modes = st.lists(
    st.tuples(st.floats(1.0, 1e4), st.floats(-2.5, 2.5)), min_size=1, max_size=3,
    unique_by=lambda m: round(m[1], 0),
)


@given(g_inf=st.floats(0.0, 1e4), m=modes)
@settings(max_examples=40, deadline=None)
def test_model_invariants(g_inf, m):
    s = PronySeries(g_inf, [g for g, _ in m], [10.0**z for _, z in m])
    w = np.logspace(-4, 4, 60)
    gp, gpp = s.storage(w), s.loss(w)
    assert np.all(gp >= g_inf - 1e-9) and np.all(gpp >= 0)
    assert np.all(np.diff(gp) >= -1e-9 * s.G0_Pa)  # G' is non-decreasing in ω
    t = np.logspace(-4, 4, 60)
    assert np.all(np.diff(s.relaxation(t)) <= 1e-9 * s.G0_Pa)  # G(t) is non-increasing
    assert np.all(gpp <= 0.5 * s.G_Pa.sum() + 1e-9)


@given(g_inf=st.floats(10.0, 1e3), m=modes)
@settings(max_examples=8, deadline=None)
def test_noise_free_data_are_fitted_exactly(g_inf, m):
    # modes at least one decade apart inside the window (so they are identifiable)
    zs = sorted({round(z) for _, z in m})
    s = PronySeries(g_inf, [m[0][0]] * len(zs), [10.0**z for z in zs])
    w = np.logspace(-3.5, 3.5, 36)
    f = fit_prony(FrequencySweep(w, s.storage(w), s.loss(w), source="exact"))
    assert max(f.rms_rel.values()) < 2e-3
    assert np.all(f.series.G_Pa >= 0) and f.series.G_inf_Pa >= 0
