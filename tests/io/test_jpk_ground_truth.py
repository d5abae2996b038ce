"""Every real JPK file in ../shared/data/jpk against its ground_truth.json."""

from __future__ import annotations

import json
import os
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import afmconfocal
from afmconfocal.io import (
    LoaderError,
    MissingCalibrationError,
    MissingChannelError,
    TruncatedDataError,
    TruncatedDataWarning,
    UnknownFormatError,
)

JPK_DIR = Path(os.environ.get("AFMCONFOCAL_SHARED", Path(__file__).resolve().parents[2].parent
                              / "shared")) / "data" / "jpk"

RTOL = 1e-12
pytestmark = pytest.mark.filterwarnings("ignore::afmconfocal.io.errors.TruncatedDataWarning")


def _truth() -> dict:
    p = JPK_DIR / "ground_truth.json"
    return json.loads(p.read_text()) if p.is_file() else {}


TRUTH = _truth()
BINARY = sorted(k for k in TRUTH if k != "_about" and not k.endswith(".tnd"))


def _load(jpk_dir, name, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedDataWarning)
        return afmconfocal.load(jpk_dir / name, allow_truncated=True, **kw)


@pytest.mark.parametrize("name", BINARY)
def test_structure(jpk_dir, jpk_truth, name):
    t = jpk_truth[name]
    curves = _load(jpk_dir, name)
    assert len(curves) == t["n_curves"]
    if "index_folders" in t:
        assert [c.metadata.index_folder for c in curves] == t["index_folders"]
        assert [c.metadata.position_index for c in curves] == t["position_index"]
    c = curves[0]
    assert len(c.segments) == t["n_segments"]
    for seg, ts in zip(c.segments, t["segments"], strict=True):
        assert seg.kind == ts["style"]
        assert seg.num_points == ts["num_points"]
        assert seg.settings.duration == pytest.approx(ts["duration_s"], rel=RTOL)
        present = [ch for ch in ts["channels"] if f"{ch}.dat" in ts["dat_files"]
                   or ts["data_types"].get(ch) == "raster-data"]
        assert list(seg.channel_names) == present
    assert c.spring_constant == t["spring_constant_N_per_m"]
    if t["sensitivity_m_per_V"] is None:
        assert c.sensitivity is None
    else:
        assert c.sensitivity == pytest.approx(t["sensitivity_m_per_V"], rel=RTOL)
    fmt = t["format"]
    if fmt.get("instrument"):
        assert c.metadata.instrument == fmt["instrument"]
    if fmt.get("source_software"):
        assert c.metadata.software == fmt["source_software"]


def _cases():
    for name in BINARY:
        for seg, values in TRUTH[name]["first_last_per_segment"].items():
            for key, v in values.items():
                yield pytest.param(name, int(seg[3:]), key, v, id=f"{name}-{seg}-{key}")


@pytest.mark.parametrize("name, seg, key, expected", list(_cases()))
def test_first_last_values(jpk_dir, name, seg, key, expected):
    channel, slot = re.fullmatch(r"(.+)\[(.+)\]", key).groups()
    curves = _load(jpk_dir, name)
    segment = curves[0].segments[seg]
    slot = None if slot == "default" else slot
    if isinstance(expected, str):  # documented as unavailable
        assert expected.startswith("not available")
        error = MissingCalibrationError if "calibration slot" in expected else MissingChannelError
        with pytest.raises(error, match=re.escape(channel)):
            segment.channel(channel, slot)
        return
    first, last, unit, n = expected
    arr = segment.channel(channel, slot)
    assert len(arr) == n
    assert arr[0] == pytest.approx(first, rel=RTOL, abs=0)
    assert arr[-1] == pytest.approx(last, rel=RTOL, abs=0)
    assert segment.unit(channel, slot) == unit


def test_map_positions_and_grid(jpk_dir, jpk_truth):
    for name in ("fmt-jpk-fd_map2x2_extracted.jpk-force-map",
                 "fmt-jpk-fd_map-data-reference-points.jpk-force-map"):
        curves = _load(jpk_dir, name)
        per_curve = jpk_truth[name]["afmformats_0.18.7"]["per_curve"]
        for c, pc in zip(curves, per_curve, strict=True):
            assert c.metadata.grid_index == (pc["grid index x"], pc["grid index y"])
            assert c.metadata.position == pytest.approx(
                (pc["position x (m)"], pc["position y (m)"]), rel=RTOL)
            force = c.segments[0].channels["vDeflection"]
            assert force[0] == pytest.approx(pc["force[0] (N)"], rel=RTOL)
            assert sum(s.settings.duration for s in c.segments) == pytest.approx(
                pc["duration (s)"], rel=RTOL)


def test_qi_map_grid(jpk_dir, jpk_truth):
    name = "fmt-jpk-fd_2020.02.07-16.29.05.036.jpk-qi-data"
    t = jpk_truth[name]["asserted_by_upstream_tests"]
    curves = _load(jpk_dir, name)
    assert len(curves) == t["curves"]
    assert [c.metadata.grid_index[0] for c in curves] == t["grid index x"]
    assert {c.metadata.grid_index[1] for c in curves} == {0}
    assert curves[0].metadata.grid_shape == (128, 128)
    assert curves[0].segments[0].channels["vDeflection"][0] == pytest.approx(
        t["curve0 force[0] (N)"], rel=RTOL)
    assert curves[0].segments[0].channel("measuredHeight", "nominal")[0] == pytest.approx(
        t["curve0 height measured[0] (m)"], rel=RTOL)


def test_spot3_upstream_values(jpk_dir, jpk_truth):
    name = "fmt-jpk-fd_spot3-0192.jpk-force"
    t = jpk_truth[name]["asserted_by_upstream_tests"]
    seg = _load(jpk_dir, name)[0].segments[0]
    assert seg.channel("height", "volts")[0] == pytest.approx(
        t["height.dat[0] after encoder only (V)"], rel=RTOL)
    assert seg.channel("height", "nominal")[0] == pytest.approx(
        t["height nominal[0] (m)"], rel=RTOL)
    assert seg.channel("height", "calibrated")[0] == pytest.approx(
        t["height calibrated[0] (m)"], rel=RTOL)
    assert seg.slots("vDeflection") == ("volts", "distance", "force")
    assert seg.settings.kind == "extend" and seg.settings.segment_type == "z-extend-force"
    # planned settings: z range 5 um in 1 s
    assert seg.settings.z_start == pytest.approx(5e-6) and seg.settings.z_end == 0.0
    assert seg.settings.speed == pytest.approx(5e-6 / 0.9999999999999998)
    assert seg.settings.setpoint_N == pytest.approx(
        seg.settings.setpoint_V * 7.000143623002982e-08 * 0.043493666407368466)
    z = np.concatenate([s.channels["height"] for s in _load(jpk_dir, name)[0]])
    assert np.ptp(z) == pytest.approx(t["z range = ptp(height piezo) (m)"], rel=RTOL)


def test_time_at_bin_centres(jpk_dir):
    seg0, seg1 = _load(jpk_dir, "fmt-jpk-fd_qi-data-2021.04.13.jpk-qi-series")[0].segments
    # the file's own raster time channel, and the derived time, agree: t_i = (i+0.5) dt
    for seg, dt in ((seg0, 2.0e-4), (seg1, 2.0e-5)):
        t = seg.channel("time")
        np.testing.assert_allclose(t, (np.arange(1000) + 0.5) * dt, rtol=1e-12)
        np.testing.assert_allclose(seg.time, t, rtol=1e-12)
    assert seg1.channel("seriesTime")[0] == pytest.approx(0.20001, rel=1e-12)


def test_calibration_overrides(jpk_dir, jpk_truth):
    name = "fmt-jpk-fd_single-modified_2023.jpk-force"
    t = jpk_truth[name]["asserted_by_upstream_tests"]
    with pytest.raises(MissingCalibrationError) as err:
        _load(jpk_dir, name)[0].segments[0].channels["vDeflection"]
    assert err.value.missing == ("spring constant",)
    assert "spring_constant=" in str(err.value) and "--spring-constant" in str(err.value)
    assert name in str(err.value)
    c = _load(jpk_dir, name, spring_constant=12)[0]
    assert c.segments[0].channels["vDeflection"][0] == pytest.approx(
        t["force[0] with spring constant=12 (N)"], rel=RTOL)
    assert c.metadata.calibration_source == {"sensitivity": "file",
                                             "spring_constant": "override"}
    c = _load(jpk_dir, name, spring_constant=10, sensitivity=0.05)[0]
    assert c.segments[0].channels["vDeflection"][0] == pytest.approx(
        t["force[0] with spring constant=10, sensitivity=0.05 (N)"], rel=RTOL)
    # overriding k on a calibrated file scales force by k_new / k_file, no offset
    name = "fmt-jpk-fd_map2x2_extracted.jpk-force-map"
    k_file = jpk_truth[name]["spring_constant_N_per_m"]
    f0 = _load(jpk_dir, name)[2].segments[0].channels["vDeflection"]
    f1 = _load(jpk_dir, name, spring_constant=10.0)[2].segments[0].channels["vDeflection"]
    np.testing.assert_allclose(f1, f0 * 10.0 / k_file, rtol=1e-12)


def test_calibration_curve_missing_both(jpk_dir):
    name = "fmt-jpk-cl_calibration_force-save-2015.02.04-11.25.21.294.jpk-force"
    seg = _load(jpk_dir, name)[0].segments[0]
    with pytest.raises(MissingCalibrationError) as err:
        seg.channels["vDeflection"]
    assert err.value.missing == ("sensitivity", "spring constant")
    assert "--sensitivity" in str(err.value) and "--spring-constant" in str(err.value)
    with pytest.raises(MissingCalibrationError) as err:
        seg.channel("vDeflection", "distance")
    assert err.value.missing == ("sensitivity",)
    assert seg.channel("vDeflection", "volts")[0] == pytest.approx(0.022752153833235454,
                                                                   rel=RTOL)


def test_truncated_file(jpk_dir):
    curves = afmconfocal.load(jpk_dir / "sample.jpk-force")
    seg = curves[0].segments[0]
    assert seg.num_points == 78635 and seg.kind == "retract"
    with pytest.raises(TruncatedDataError, match="holds 1000 values but the header promises 78635"):
        seg.channels["vDeflection"]
    with pytest.warns(TruncatedDataWarning):
        seg = afmconfocal.load(jpk_dir / "sample.jpk-force", allow_truncated=True)[0][0]
        assert len(seg.channels["vDeflection"]) == 1000
    assert seg.channels["vDeflection"][0] == pytest.approx(-2.98158446715e-11, rel=1e-10)
    assert seg.channel("height", "nominal")[0] == pytest.approx(3.90831266155e-05, rel=1e-10)
    assert len(seg.time) == 1000 and seg.time[0] == pytest.approx(0.5 * 15.727 / 78635)
    for missing in ("hDeflection", "capacitiveSensorHeight"):
        with pytest.raises(MissingChannelError, match="absent from the archive"):
            seg.channel(missing)


def test_thermal_noise_file_is_not_a_curve(jpk_dir):
    tnd = next(jpk_dir.glob("*.tnd"))
    with pytest.raises(UnknownFormatError, match="thermal-noise"):
        afmconfocal.load(tnd)


def test_errors_are_exceptions():
    # afmformats' MissingMetaDataError derives from BaseException; ours must not
    for cls in (LoaderError, MissingCalibrationError, TruncatedDataError, MissingChannelError):
        assert issubclass(cls, Exception)
