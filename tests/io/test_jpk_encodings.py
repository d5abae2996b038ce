"""Every JPK data type, inline (format 0.x) keys, and lazy map decoding."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

import afmconfocal
from afmconfocal.io.jpk import archive as archive_module

N = 50
TYPES = [  # (data.type, encoder.type, numpy dtype, encoded?)
    ("short", "signedshort", ">i2", True),
    ("short-data", "unsignedshort", ">u2", True),
    ("integer-data", "signedinteger", ">i4", True),
    ("memory-integer-data", "unsignedinteger-limited", ">u4", True),
    ("long", "signedlong", ">i8", True),
    ("long-data", "unsignedlong", ">u8", True),
    ("float-data", None, ">f4", False),
    ("double", None, ">f8", False),
]


def _inline_file(tmp_path, data_type, encoder, dtype, encoded):
    rng = np.random.default_rng(7)
    info = np.iinfo(dtype) if encoded else None
    raw = (rng.integers(max(info.min, -(2**40)), min(info.max, 2**40), N).astype(dtype)
           if encoded else (rng.standard_normal(N) * 0.3).astype(dtype))
    mult, off = 3.0e-4, -0.5
    props = [
        f"force-segment-header.num-points={N}", "force-segment-header.duration=0.5",
        "force-segment-header.settings.style=extend",
        "channels.list=vDeflection time",
        "channel.vDeflection.data.file.name=channels/vDeflection.dat",
        f"channel.vDeflection.data.type={data_type}",
        "channel.vDeflection.conversion-set.conversions.list=distance force",
        "channel.vDeflection.conversion-set.conversions.default=force",
        "channel.vDeflection.conversion-set.conversions.base=volts",
        "channel.vDeflection.conversion-set.conversion.distance.defined=true",
        "channel.vDeflection.conversion-set.conversion.distance.base-calibration-slot=volts",
        "channel.vDeflection.conversion-set.conversion.distance.scaling.multiplier=5.0E-8",
        "channel.vDeflection.conversion-set.conversion.distance.scaling.offset=0.0",
        "channel.vDeflection.conversion-set.conversion.distance.scaling.unit.unit=m",
        "channel.vDeflection.conversion-set.conversion.force.defined=true",
        "channel.vDeflection.conversion-set.conversion.force.base-calibration-slot=distance",
        "channel.vDeflection.conversion-set.conversion.force.scaling.multiplier=0.1",
        "channel.vDeflection.conversion-set.conversion.force.scaling.offset=0.0",
        "channel.vDeflection.conversion-set.conversion.force.scaling.unit.unit=N",
        "channel.time.data.type=raster-data", "channel.time.data.start=0.005",
        "channel.time.data.step=0.01", f"channel.time.data.num-points={N}",
    ]
    if encoded:
        props += [f"channel.vDeflection.data.encoder.type={encoder}",
                  f"channel.vDeflection.data.encoder.scaling.multiplier={mult!r}",
                  f"channel.vDeflection.data.encoder.scaling.offset={off!r}",
                  "channel.vDeflection.data.encoder.scaling.unit.unit=V"]
    path = tmp_path / f"{data_type}.jpk-force"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("header.properties", "file-format-version=0.12\ntype=force-scan-series\n")
        zf.writestr("segments/0/segment-header.properties", "\n".join(props))
        zf.writestr("segments/0/channels/vDeflection.dat", raw.tobytes())
    volts = raw.astype(np.float64) * mult + off if encoded else raw.astype(np.float64)
    return path, volts


@pytest.mark.parametrize("data_type, encoder, dtype, encoded", TYPES)
def test_data_types(tmp_path, data_type, encoder, dtype, encoded):
    path, volts = _inline_file(tmp_path, data_type, encoder, dtype, encoded)
    seg = afmconfocal.load(path)[0].segments[0]
    np.testing.assert_array_equal(seg.channel("vDeflection", "volts"), volts)
    np.testing.assert_allclose(seg.channels["vDeflection"], volts * 5e-8 * 0.1, rtol=1e-15)
    np.testing.assert_allclose(seg.channel("time"), (np.arange(N) + 0.5) * 0.01, rtol=1e-12)
    assert seg.kind == "extend" and seg.num_points == N


def test_map_curves_decode_on_access(monkeypatch):
    path = Path(__file__).resolve().parents[2] / "sample_data" / "map_4x4_tilted.jpk-force-map"
    read: list[str] = []
    original = archive_module.JPKArchive.read

    def spy(self, name, **kw):
        read.append(name)
        return original(self, name, **kw)

    monkeypatch.setattr(archive_module.JPKArchive, "read", spy)
    curves = afmconfocal.load(path)
    assert len(curves) == 16
    assert all(not n.startswith("index/") for n in read)  # opening reads no curve
    curves[9]
    assert {n.split("/")[1] for n in read if n.startswith("index/")} == {"9"}
    assert not any(n.endswith(".dat") for n in read)  # headers only until data is asked for
    curves[9].segments[0].channels["vDeflection"]
    assert [n for n in read if n.endswith(".dat")] == [
        "index/9/segments/0/channels/vDeflection.dat"]
