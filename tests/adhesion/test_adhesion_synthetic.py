"""analyse_adhesion on synthetic JKR files (lever in series, tilt, 0.5 % noise) with truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from golden import assert_same_file

import afmconfocal
from afmconfocal.adhesion import AdhesionResult, analyse_adhesion
from afmconfocal.synth.adhesion_files import ADHESION_CASES, adhesion_curve, generate

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory) -> list[tuple[str, dict, AdhesionResult]]:
    """The committed sample files plus two more seeds written to a temporary folder."""
    paths = sorted(SAMPLE.glob("adhesion_*.jpk-force"))
    assert len(paths) == len(ADHESION_CASES), "run: afmconfocal synth --only adhesion"
    for seed in (1, 2):
        out = tmp_path_factory.mktemp(f"adh{seed}")
        paths += [p for p in generate(out, seed) if p.suffix == ".jpk-force"]
    rows = []
    for p in paths:
        truth = json.loads(p.with_name(p.name + ".truth.json").read_text())
        curve = afmconfocal.load(p)[0]
        rows.append((p.name, truth, analyse_adhesion(curve, radius=truth["radius_m"])))
    return rows


def test_generate_is_deterministic(tmp_path):
    a = generate(tmp_path / "a", 0)
    b = generate(tmp_path / "b", 0)
    assert [p.name for p in a] == [p.name for p in b]
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes()
    # the committed sample files are the seed-0 output (compared as data, so a change of
    # the writer's header layout does not break this)
    for p in a:
        if p.suffix != ".jpk-force":
            assert_same_file(p, SAMPLE / p.name)  # numbers to 1e-12: CPUs round differently
            continue
        new, old = afmconfocal.load(p)[0], afmconfocal.load(SAMPLE / p.name)[0]
        assert new.kinds == old.kinds, p.name
        for sn, so in zip(new.segments, old.segments, strict=True):
            for ch in ("vDeflection", "measuredHeight", "height"):
                np.testing.assert_allclose(sn.channels[ch], so.channels[ch], rtol=1e-8,
                                           atol=1e-15, err_msg=f"{p.name} {ch}")
    assert sum(p.stat().st_size for p in a) < 500_000


def test_truth_is_physical():
    # the measured minimum force is F(a_c) = −(3/2)πWR for any lever stiffness
    for k in (0.2, 1.0, 5.0):
        _, t = adhesion_curve(np.random.default_rng(0), W=20e-3, E_star=100e3, k=k, noise=0.0)
        assert t["detached"]
        assert -t["min_retract_force_N"] == pytest.approx(t["pull_off_force_N"], rel=2e-4)


def test_work_of_adhesion_within_3_percent(synthetic):
    n = 0
    for name, t, r in synthetic:
        if not t["detached"]:
            continue
        n += 1
        assert r.W_ad_J_m2 == pytest.approx(t["W_J_m2"], rel=0.03), name
        assert r.pull_off_force_N == pytest.approx(t["pull_off_force_N"], rel=0.03), name
        assert not r.W_ad_is_lower_bound, name
    assert n >= 12


def test_two_point_modulus_within_5_percent(synthetic):
    for name, t, r in synthetic:
        if t["detached"]:
            assert r.E_star_two_point_Pa == pytest.approx(t["E_star_Pa"], rel=0.05), name
            assert r.delta_delta_m == pytest.approx(t["delta_delta_m"], rel=0.03), name


def test_full_jkr_fit(synthetic):
    for name, t, r in synthetic:
        assert r.E_star_fit_Pa == pytest.approx(t["E_star_Pa"], rel=0.05), name
        assert r.W_fit_J_m2 == pytest.approx(t["W_J_m2"], rel=0.03), name
        assert r.surface_fit_m == pytest.approx(t["surface_height_m"], abs=50e-9), name


def test_work_of_separation_and_contact_point(synthetic):
    for name, t, r in synthetic:
        # the sampled curve misses the last sliver before the jump-off (a ~ √(h_j − h))
        assert r.work_of_separation_J == pytest.approx(t["work_of_separation_J"], rel=0.05), name
        assert r.contact_point_m == pytest.approx(t["surface_height_m"], abs=20e-9), name
        assert r.regime == "JKR" and r.maugis_lambda > 5, name


def test_pull_off_not_reached_flagged_and_no_false_flags(synthetic):
    attached = [(name, t, r) for name, t, r in synthetic if not t["detached"]]
    assert len(attached) >= 6
    for name, t, r in synthetic:
        flagged = "pull_off_not_reached" in r.flags
        assert flagged == (not t["detached"]), name
        assert r.W_ad_is_lower_bound == flagged, name
        if flagged:
            # a lower bound: the deepest force seen, never much above the true F_ad
            assert r.W_ad_J_m2 <= 1.03 * t["W_J_m2"], name
            assert np.isnan(r.E_star_two_point_Pa), name
        else:
            assert r.flags == (), name


def test_row_keys(synthetic):
    result = next(r for _, t, r in synthetic if t["detached"])
    row = result.as_row()
    for key in ("W_ad_J_m2", "E_star_Pa", "F_pull_off_N", "flags", "W_ad_is_lower_bound",
                "E_star_fit_Pa", "work_of_separation_J", "contact_point_m"):
        assert key in row
    assert isinstance(row["flags"], str)
    assert row["E_star_Pa"] == result.E_star_two_point_Pa
    assert row["F_pull_off_N"] == result.pull_off_force_N
