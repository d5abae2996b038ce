"""sample_data/ is what the generators write (the same data on any CPU) and loads with its truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from golden import assert_same_file

import afmconfocal
from afmconfocal.synth import run_generators

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"


@pytest.mark.parametrize("generator", ["jpk", "virtual"])
def test_generator_is_deterministic_and_committed(tmp_path, generator):
    """``virtual``: the lateral tests, stacks, normal curves, rheometer tables and the
    calibration recorded from the shipped fem results, without running fem."""
    written = run_generators(tmp_path, [generator], seed=0)
    assert written
    for path in written:
        assert_same_file(path, SAMPLE / path.name)


def test_hand_made_lateral_signatures_are_deterministic_and_not_in_the_sample(tmp_path):
    """The hand-made signatures stay for tests (``--only lateral``), outside sample_data."""
    first = run_generators(tmp_path / "a", ["lateral"], seed=0)
    again = run_generators(tmp_path / "b", ["lateral"], seed=0)
    assert [p.name for p in first] == [p.name for p in again]
    for a, b in zip(first, again, strict=True):
        assert_same_file(b, a)
    assert not [p for p in first if p.name.startswith("lateral_")
                and (SAMPLE / p.name).exists()]
    assert not (SAMPLE / "calibration_loops_glass.jpk-force").exists()


def test_indentation_curve_against_truth():
    path = SAMPLE / "indentation_hertz.jpk-force"
    truth = json.loads(path.with_name(path.name + ".truth.json").read_text())
    (curve,) = afmconfocal.load(path)
    assert curve.kinds == ("extend", "retract")
    assert curve.spring_constant == truth["spring_constant_N_per_m"]
    assert curve.sensitivity == truth["sensitivity_m_per_V"]
    ext, ret = curve.segments
    assert ext.num_points == truth["points"] and ext.settings.duration == truth["duration_s"]
    assert ext.settings.speed == pytest.approx(truth["speed_m_per_s"], rel=1e-12)
    f = ext.channels["vDeflection"]
    assert f.max() == pytest.approx(truth["max_force_N"], abs=5 * truth["noise_N"])
    assert ret.channels["vDeflection"].min() == pytest.approx(truth["min_retract_force_N"],
                                                              abs=5 * truth["noise_N"])
    # far from the surface the force is noise only
    h = ext.channels["height"]
    free = h > truth["contact_height_m"] + 0.5e-6
    assert np.std(f[free]) == pytest.approx(truth["noise_N"], rel=0.15)


def test_map_against_truth():
    path = SAMPLE / "map_4x4_tilted.jpk-force-map"
    truth = json.loads(path.with_name(path.name + ".truth.json").read_text())
    curves = afmconfocal.load(path)
    assert len(curves) == 16
    for c, t in zip(curves, truth["curves"], strict=True):
        assert c.metadata.grid_index == tuple(t["grid_index"])
        assert c.metadata.position == pytest.approx(tuple(t["position_m"]), rel=1e-12)
        assert c.segments[0].channels["vDeflection"].max() == pytest.approx(
            t["max_force_N"], abs=1e-10)
