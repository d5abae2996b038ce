"""afmconfocal against afmformats 0.18.7 (an independent reader) on the same files."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

import afmconfocal
from afmconfocal.io.jpk import WriterCurve, WriterSegment, write_jpk_force, write_jpk_force_map

afmformats = pytest.importorskip("afmformats", reason="afmformats (test extra) not installed")

JPK_DIR = Path(os.environ.get("AFMCONFOCAL_SHARED", Path(__file__).resolve().parents[2].parent
                              / "shared")) / "data" / "jpk"
_TRUTH = (json.loads((JPK_DIR / "ground_truth.json").read_text())
          if (JPK_DIR / "ground_truth.json").is_file() else {})
READABLE = sorted(k for k, v in _TRUTH.items()
                  if isinstance(v, dict) and v.get("afmformats_0.18.7", {}).get("loads"))

# afmformats' aliases (it takes the first matching file in its sorted list)
MEASURED = ("strainGaugeHeight", "capacitiveSensorHeight", "measuredHeight")
PIEZO = ("height", "head-height")


def _concat(curve, name, slot):
    return np.concatenate([s.channel(name, slot) for s in curve.segments])


@pytest.mark.parametrize("name", READABLE)
def test_same_arrays_as_afmformats(jpk_dir, name):
    theirs = afmformats.load_data(jpk_dir / name)
    ours = afmconfocal.load(jpk_dir / name)
    assert len(theirs) == len(ours)
    for t, c in zip(theirs, ours, strict=True):
        np.testing.assert_array_equal(t["force"], _concat(c, "vDeflection", "force"))
        for col, aliases, slot in (("height (measured)", MEASURED, "nominal"),
                                   ("height (piezo)", PIEZO, "calibrated")):
            names = [a for a in aliases if all(a in s.channel_names for s in c.segments)]
            assert any(np.array_equal(t[col], _concat(c, a, slot)) for a in names), col
        assert t.metadata["spring constant"] == c.spring_constant
        assert t.metadata["sensitivity"] == c.sensitivity
        # afmformats puts samples at i*dt; JPK (and afmconfocal) at bin centres (i+0.5)*dt
        seg0 = c.segments[0]
        dt = seg0.settings.duration / seg0.num_points
        n0 = seg0.num_points
        np.testing.assert_allclose(seg0.time - t["time"][:n0], dt / 2, rtol=1e-9)


def _synthetic_curve(rng, n=400, k=0.05, s=5e-8, position=(0.0, 0.0), index=0):
    z = np.linspace(0, 5e-6, n)
    force = 0.05 * np.maximum(z - 3e-6, 0) + 1e-11 * rng.standard_normal(n)
    lateral = 0.2 * np.tanh((z - 2e-6) / 1e-6) + 1e-3 * rng.standard_normal(n)
    ext = {"vDeflection": force, "hDeflection": lateral, "height": 55e-6 - z,
           "measuredHeight": 60e-6 - z + 1e-9 * rng.standard_normal(n)}
    ret = {key: v[::-1].copy() for key, v in ext.items()}
    return WriterCurve([WriterSegment("extend", 1.0, ext), WriterSegment("retract", 0.5, ret)],
                       spring_constant=k, sensitivity=s, position=position, position_index=index)


def test_writer_round_trip_through_afmformats(tmp_path):
    rng = np.random.default_rng(1)
    wc = _synthetic_curve(rng)
    path = write_jpk_force(tmp_path / "synthetic.jpk-force", wc)
    ours = afmconfocal.load(path)[0]
    theirs = afmformats.load_data(path)[0]
    for col, name in (("force", "vDeflection"), ("height (piezo)", "height"),
                      ("height (measured)", "measuredHeight")):
        np.testing.assert_array_equal(theirs[col], np.concatenate(
            [s.channels[name] for s in ours.segments]))
    assert theirs.metadata["spring constant"] == ours.spring_constant == 0.05
    assert theirs.metadata["sensitivity"] == ours.sensitivity == 5e-8
    # and the written values come back to within the 32-bit quantisation
    for ws, seg in zip(wc.segments, ours.segments, strict=True):
        assert seg.kind == ws.kind and seg.settings.duration == ws.duration
        for name, values in ws.channels.items():
            got = seg.channels[name]
            assert np.max(np.abs(got - values)) <= 1e-9 * np.ptp(values)
        np.testing.assert_allclose(seg.channels["time"], seg.time, rtol=1e-12)
        assert seg.unit("hDeflection") == "V" and seg.unit("vDeflection") == "N"


def test_map_writer_round_trip_through_afmformats(tmp_path):
    rng = np.random.default_rng(2)
    shape, size = (3, 2), (30e-6, 20e-6)
    curves = []
    for idx in range(6):
        row, k = divmod(idx, 3)
        col = 2 - k if row % 2 else k
        x = -15e-6 + (col + 0.5) * 10e-6
        y = -10e-6 + (row + 0.5) * 10e-6
        curves.append(_synthetic_curve(rng, n=200, position=(x, y), index=idx))
    path = write_jpk_force_map(tmp_path / "map.jpk-force-map", curves, grid_shape=shape,
                               grid_size=size, back_and_forth=True)
    ours = afmconfocal.load(path)
    theirs = afmformats.load_data(path)
    assert len(ours) == len(theirs) == 6
    for t, c in zip(theirs, ours, strict=True):
        assert (t.metadata["grid index x"], t.metadata["grid index y"]) == c.metadata.grid_index
        np.testing.assert_array_equal(t["force"], np.concatenate(
            [s.channels["vDeflection"] for s in c.segments]))
    assert [c.metadata.grid_index for c in ours] == [(0, 0), (1, 0), (2, 0), (2, 1), (1, 1),
                                                     (0, 1)]
