"""JPK Data Processing text exports and thermal-noise exports."""

from __future__ import annotations

import numpy as np
import pytest

import afmconfocal
from afmconfocal.io import CorruptFileError, MissingCalibrationError, MissingChannelError
from afmconfocal.io.jpk import read_thermal_noise, write_jpk_text
from afmconfocal.io.jpk.thermal import parse_quantity

# A DP 6.1 export in the layout of reference/jpk-formats.md §11 (CRLF, float32 values).
K, S, HM = 0.07166289881943068, 9.305419498141223e-08, 0.7
ROWS = [(1.0e-5, -2.1227542e-11, 6.0452272e-5, 6.9782254e-5, 0.00125),
        (1.1e-5, 3.5e-11, 6.0e-5, 6.9e-5, 0.00375),
        (1.2e-5, 8.0e-11, 5.9e-5, 6.8e-5, 0.00625),
        (1.3e-5, 1.5e-10, 5.8e-5, 6.7e-5, 0.00875)]
EXPORT = "\r\n".join([
    "# TEXT EXPORT",
    "# data-description.comment: ",
    "# data-description.instrument: JPK00758-CellHesion-200",
    "# data-description.source-software: 4.2.49",
    "# data-description.modification-software: 6.1.198",
    "# xPosition: ----", "# yPosition: ----", "# approachID: 2015.02.04-11.25.21",
    "# force-settings.relative-setpoint: 0.5",
    "# feedbackMode: contact", "# traceScanTime: 0.01", "# retraceScanTime: 0.01",
    "# date: Wed Feb 04 11:25:21 CET 2015", "#",
    "# segmentIndex: 0", "# recorded-num-points: 4", "# segment: extend",
    "# columns: verticalTipPosition vDeflection height capacitiveSensorHeight time",
    '# fancyNames: "Vertical Tip Position" "Vertical Deflection" "Height" '
    '"Head Height (measured)" "Segment Time"',
    f"# heightMultiplier: {HM}", "# heightOffset: 0.0", f"# sensitivity: {S}",
    f"# springConstant: {K}", "# calibrationSlots: nominal force nominal nominal elapsed",
    "# units: m N m m s",
    *(" ".join(f"{v:.8g}" for v in r) for r in ROWS), "",
    "# segmentIndex: 1", "# recorded-num-points: 4", "# segment: retract",
    "# columns: verticalTipPosition vDeflection height capacitiveSensorHeight time",
    f"# heightMultiplier: {HM}", "# heightOffset: 0.0", f"# sensitivity: {S}",
    f"# springConstant: {K}", "# calibrationSlots: nominal force nominal nominal elapsed",
    "# units: m N m m s",
    *(" ".join(f"{v:.8g}" for v in r) for r in ROWS[::-1]), "", ""])


@pytest.fixture
def export(tmp_path):
    p = tmp_path / "curve.txt"
    p.write_bytes(EXPORT.encode("latin-1"))
    return p


def test_read_dp_export(export):
    curves = afmconfocal.load(export)
    assert len(curves) == 1
    c = curves[0]
    assert c.kinds == ("extend", "retract")
    assert c.spring_constant == K and c.sensitivity == S
    assert c.metadata.format == "jpk-txt" and c.metadata.position is None
    assert c.metadata.instrument == "JPK00758-CellHesion-200"
    seg = c.segments[0]
    assert seg.num_points == 4
    f = np.array([r[1] for r in ROWS])
    np.testing.assert_array_equal(seg.channels["vDeflection"], f)
    np.testing.assert_allclose(seg.channel("vDeflection", "volts"), f / K / S, rtol=1e-14)
    np.testing.assert_allclose(seg.channel("vDeflection", "distance"), f / K, rtol=1e-14)
    h = np.array([r[2] for r in ROWS])
    np.testing.assert_array_equal(seg.channel("height", "nominal"), h)
    np.testing.assert_allclose(seg.channels["height"], HM * h, rtol=1e-14)  # calibrated
    assert seg.unit("vDeflection") == "N" and seg.unit("time") == "s"
    # duration from the bin-centred time column: 4 points, dt = 2.5 ms
    assert seg.settings.duration == pytest.approx(0.01, rel=1e-9)
    np.testing.assert_allclose(seg.time, [r[4] for r in ROWS], rtol=1e-9)
    with pytest.raises(MissingChannelError):
        seg.channel("hDeflection")


def test_text_overrides(export):
    seg = afmconfocal.load(export, spring_constant=2 * K)[0].segments[0]
    f = np.array([r[1] for r in ROWS])
    np.testing.assert_allclose(seg.channels["vDeflection"], 2 * f, rtol=1e-14)


def test_text_without_calibration(tmp_path):
    text = EXPORT.replace(f"# springConstant: {K}\r\n", "")
    p = tmp_path / "nok.txt"
    p.write_bytes(text.encode("latin-1"))
    seg = afmconfocal.load(p)[0].segments[0]
    # the force column is exported as is; volts need the (missing) spring constant
    assert seg.channels["vDeflection"][0] == pytest.approx(ROWS[0][1])
    with pytest.raises(MissingCalibrationError, match="spring constant"):
        seg.channel("vDeflection", "volts")


@pytest.mark.parametrize("bad", ["0", "0.0", "nan", "inf"])
def test_text_with_an_unusable_calibration_value(tmp_path, bad):
    # a damaged header (found by the fuzz test: a spring constant cut to "0."): the value
    # cannot calibrate, so asking for volts fails as for a missing one, naming the file
    text = EXPORT.replace(f"# springConstant: {K}", f"# springConstant: {bad}")
    p = tmp_path / "zero.txt"
    p.write_bytes(text.encode("latin-1"))
    seg = afmconfocal.load(p)[0].segments[0]
    assert seg.channels["vDeflection"][0] == pytest.approx(ROWS[0][1])
    with pytest.raises(MissingCalibrationError, match="spring constant") as err:
        seg.channel("vDeflection", "volts")
    assert err.value.path == str(p)


def test_bad_rows_name_the_line(tmp_path):
    text = EXPORT.replace(f"{ROWS[2][0]:.8g} ", "oops ", 1)
    p = tmp_path / "bad.txt"
    p.write_bytes(text.encode("latin-1"))
    with pytest.raises(CorruptFileError, match=r"line 2\d: not a number"):
        afmconfocal.load(p)[0]


def test_round_trip_of_real_file_through_text(jpk_dir, tmp_path):
    src = afmconfocal.load(jpk_dir / "fmt-jpk-sr_cell1-0008.jpk-force")
    path = write_jpk_text(tmp_path / "sr.txt", src)
    back = afmconfocal.load(path)
    assert back[0].kinds == ("pause", "extend", "pause", "retract")
    for a, b in zip(src[0].segments, back[0].segments, strict=True):
        assert a.num_points == b.num_points
        assert b.settings.duration == a.settings.duration
        for name in a.channel_names:
            slot = b.slots(name)[0]
            np.testing.assert_array_equal(b.channel(name, slot), a.channel(name, slot))
        np.testing.assert_allclose(b.channel("vDeflection", "volts"),
                                   a.channel("vDeflection", "volts"), rtol=1e-12)


def test_map_export_has_one_curve_per_index(jpk_dir, tmp_path):
    src = afmconfocal.load(jpk_dir / "fmt-jpk-fd_map-data-reference-points.jpk-force-map")
    back = afmconfocal.load(write_jpk_text(tmp_path / "map.txt", src))
    assert len(back) == 3
    assert [c.metadata.index_folder for c in back] == [109, 129, 416]
    np.testing.assert_array_equal(back[2].segments[1].channels["vDeflection"],
                                  src[2].segments[1].channels["vDeflection"])


def test_thermal_noise(jpk_dir, jpk_truth):
    name = "PFQNM-H2O-thermal-noise-data_vDeflection_2022.01.12-11.37.51.tnd"
    t = jpk_truth[name]
    tn = read_thermal_noise(jpk_dir / name)
    assert tn.sensitivity == pytest.approx(t["sensitivity_m_per_V"], rel=1e-12)
    assert tn.spring_constant == pytest.approx(t["spring_constant_N_per_m"], rel=1e-12)
    assert tn.resonance_frequency == pytest.approx(t["resonance_frequency_Hz"], rel=1e-12)
    assert tn.quality_factor == pytest.approx(t["quality_factor"], rel=1e-12)
    assert tn.temperature == pytest.approx(t["temperature_K"], rel=1e-12)
    assert len(tn.frequency) == t["data_rows"]
    assert list(tn.columns) == t["columns"]
    assert tn.frequency[-1] == t["frequency_last_Hz"]
    np.testing.assert_allclose(np.diff(tn.frequency), t["frequency_step_Hz"], rtol=1e-12)
    np.testing.assert_array_equal(tn.psd[0], t["first_row"][1:])
    np.testing.assert_array_equal(tn.psd[-1], t["last_row"][1:])


@pytest.mark.parametrize("text, value, unit", [
    ("11.0399 nm/V", 1.10399e-08, "m/V"), ("45.8785 mN/m", 0.0458785, "N/m"),
    ("24.25 kHz", 24250.0, "Hz"), ("25.0 ℃", 298.15, "K"),
    ("4.501×10⁻¹⁰ V²/Hz", 4.501e-10, "V²/Hz"), ("92.12 µV/√Hz", 9.212e-05, "V/√Hz"),
    ("2.050", 2.05, "")])
def test_parse_quantity(text, value, unit):
    v, u = parse_quantity(text)
    assert v == pytest.approx(value, rel=1e-12) and u == unit
