"""Confocal stack loaders: ImageJ / Fiji / OME TIFF, HDF5 layout, LIF (readlif), errors."""

from __future__ import annotations

import os
import sys
import types
from pathlib import Path

import h5py
import numpy as np
import pytest
import tifffile

from afmconfocal.io import load_stack
from afmconfocal.io.errors import (
    CorruptFileError,
    EmptyStackError,
    LoaderError,
    MissingPixelSizeError,
    UnknownFormatError,
)
from afmconfocal.io.stack import Orientation, finish_stack
from afmconfocal.io.stack_hdf5 import write_hdf5_stack

FRAMES = (np.arange(3 * 20 * 30, dtype=np.uint16).reshape(3, 20, 30) % 977)


def test_imagej_hyperstack_sizes_and_interval(tmp_path: Path) -> None:
    p = tmp_path / "s.tif"
    tifffile.imwrite(p, FRAMES, imagej=True, resolution=(1 / 0.2, 1 / 0.25),
                     metadata={"axes": "TYX", "unit": "um", "finterval": 0.53})
    s = load_stack(p)
    assert s.frames.shape == (3, 20, 30)
    np.testing.assert_array_equal(s.frames, FRAMES)
    assert s.pixel_size_x_m == pytest.approx(0.2e-6, rel=1e-6)
    assert s.pixel_size_z_m == pytest.approx(0.25e-6, rel=1e-6)
    np.testing.assert_allclose(s.frame_times_s, [0, 0.53, 1.06])
    assert s.metadata["format"] == "imagej-tiff"
    assert s.path == str(p)


def test_fiji_export_of_lif_xzt_takes_z_from_yresolution_not_spacing(tmp_path: Path) -> None:
    """Fiji opens a LIF x-z-t scan as XY-T with z as Y (Bio-Formats "XZ scan - swap Y and
    Z"); its TIFF carries the z step in YResolution, unit 'micron', and a 'spacing' that is
    not the z pixel. The readlif test file's values: 128 × 128 px, 0.1403 µm, 0.53 s."""
    p = tmp_path / "xzt_fiji.tif"
    dx = 1 / 7.1286
    dz = 1 / 7.1287
    data = np.random.default_rng(0).integers(0, 255, (20, 128, 128), dtype=np.uint8)
    tifffile.imwrite(p, data, imagej=True, resolution=(1 / dx, 1 / dz),
                     metadata={"axes": "TYX", "unit": "micron", "finterval": 0.53,
                               "spacing": 5.0})
    s = load_stack(p)
    assert s.frames.shape == (20, 128, 128)
    assert s.pixel_size_x_m == pytest.approx(dx * 1e-6, rel=1e-5)
    assert s.pixel_size_z_m == pytest.approx(dz * 1e-6, rel=1e-5)
    assert s.frame_times_s[-1] == pytest.approx(19 * 0.53)
    assert s.orientation.z_stored_as == "Y"
    assert "imagej_spacing_note" in s.metadata


def test_ome_tiff_physical_sizes(tmp_path: Path) -> None:
    p = tmp_path / "s.ome.tif"
    tifffile.imwrite(p, FRAMES, ome=True, metadata={
        "axes": "TYX", "PhysicalSizeX": 0.2, "PhysicalSizeXUnit": "µm",
        "PhysicalSizeY": 300.0, "PhysicalSizeYUnit": "nm", "TimeIncrement": 0.25,
        "TimeIncrementUnit": "s"})
    s = load_stack(p)
    assert s.metadata["format"] == "ome-tiff"
    assert s.pixel_size_x_m == pytest.approx(0.2e-6)
    assert s.pixel_size_z_m == pytest.approx(0.3e-6)
    np.testing.assert_allclose(s.frame_times_s, [0, 0.25, 0.5])


def test_hdf5_layout_round_trip(tmp_path: Path) -> None:
    st = finish_stack(FRAMES, path=None, pixel_size_x_m=0.1e-6, pixel_size_z_m=0.2e-6,
                      frame_times_s=np.array([0.0, 0.4, 0.9]),
                      orientation=Orientation(air_side="top", flip_z=True),
                      metadata={"objective_na": 0.85})
    p = write_hdf5_stack(tmp_path / "s.h5", st)
    s = load_stack(p)
    np.testing.assert_array_equal(s.frames, FRAMES)
    assert (s.pixel_size_x_m, s.pixel_size_z_m) == (0.1e-6, 0.2e-6)
    np.testing.assert_allclose(s.frame_times_s, [0.0, 0.4, 0.9])
    assert s.orientation.air_side == "top" and s.orientation.flip_z
    assert s.metadata["objective_na"] == 0.85


def test_missing_pixel_size_names_file_and_override_supplies_it(tmp_path: Path) -> None:
    p = tmp_path / "plain.tif"
    tifffile.imwrite(p, FRAMES[0])
    with pytest.raises(MissingPixelSizeError) as exc:
        load_stack(p)
    assert str(p) in str(exc.value) and exc.value.missing
    s = load_stack(p, pixel_size_x_m=1e-7, pixel_size_z_m=2e-7, frame_interval_s=1.0)
    assert s.frames.shape == (1, 20, 30) and s.pixel_size_z_m == 2e-7


def test_empty_stack(tmp_path: Path) -> None:
    p = tmp_path / "empty.h5"
    with h5py.File(p, "w") as h5:
        ds = h5.create_dataset("frames", data=np.zeros((0, 20, 30), np.uint16))
        ds.attrs["pixel_size_x_m"] = 1e-7
        ds.attrs["pixel_size_z_m"] = 1e-7
    with pytest.raises(EmptyStackError, match="empty.h5"):
        load_stack(p)


def test_unknown_and_unreadable_files(tmp_path: Path) -> None:
    p = tmp_path / "x.tif"
    p.write_bytes(b"not an image at all")
    with pytest.raises(UnknownFormatError, match="x.tif"):
        load_stack(p)
    with pytest.raises(CorruptFileError):
        load_stack(tmp_path / "missing.tif")
    bad = tmp_path / "bad.tif"
    bad.write_bytes(b"II*\x00" + b"\x00" * 10)
    with pytest.raises(LoaderError, match="bad.tif"):
        load_stack(bad)


class _FakeLifImage:
    """Mimics readlif's LifImage for an x-z-t scan (dims X, Z, T)."""

    def __init__(self) -> None:
        self.name = "xzt"
        self.dims_n = {1: 30, 3: 20, 4: 3}
        self.scale_n = {1: 5.0, 3: 4.0, 4: 2.0}
        self.channels = 1
        self.bit_depth = (8,)
        self.settings = {"ScanMode": "xzt", "FlipY": "1", "FlipX": "0",
                         "IsInverseMicroscopeModel": "1", "NumericalAperture": "0.85"}

    def get_plane(self, display_dims=None, c=0, requested_dims=None):
        from PIL import Image

        return Image.fromarray(FRAMES[requested_dims[4]].astype(np.uint8))


def test_lif_reader_maps_dims_scales_and_flags(tmp_path: Path, monkeypatch) -> None:
    fake_img = _FakeLifImage()

    class FakeLif:
        def __init__(self, path):
            self.image_list = [{"dims_n": fake_img.dims_n}]

        def get_image(self, i):
            return fake_img

    mod = types.ModuleType("readlif.reader")
    mod.LifFile = FakeLif
    monkeypatch.setitem(sys.modules, "readlif", types.ModuleType("readlif"))
    monkeypatch.setitem(sys.modules, "readlif.reader", mod)
    p = tmp_path / "scan.lif"
    p.write_bytes((0x70).to_bytes(4, "little") + b"\x00" * 12)
    s = load_stack(p)
    assert s.frames.shape == (3, 20, 30)
    np.testing.assert_array_equal(s.frames, FRAMES.astype(np.uint8))
    assert s.pixel_size_x_m == pytest.approx(0.2e-6)
    assert s.pixel_size_z_m == pytest.approx(0.25e-6)
    np.testing.assert_allclose(s.frame_times_s, [0, 0.5, 1.0])
    assert s.orientation.flip_z and not s.orientation.flip_x and s.orientation.inverted_stand
    assert s.metadata["ScanMode"] == "xzt" and s.metadata["format"] == "lif"


@pytest.mark.skipif(not os.environ.get("AFMCONFOCAL_LIF"),
                    reason="no real Leica file: set AFMCONFOCAL_LIF to an x-z(-t) .lif "
                           "(e.g. readlif's tests/artifacts/xz-example/xz-example.lif)")
def test_real_lif_file() -> None:  # pragma: no cover - needs a real file
    pytest.importorskip("readlif")
    s = load_stack(os.environ["AFMCONFOCAL_LIF"])
    assert s.n_frames >= 1 and s.pixel_size_x_m > 0 and s.pixel_size_z_m > 0
    assert s.metadata["format"] == "lif"


def _write_minimal_lif(path: Path, frames: np.ndarray, dx_m: float, dz_m: float,
                       dt_s: float) -> None:
    """A minimal LAS X-style LIF (version-2 memory blocks) holding one 8-bit x-z-t image,
    laid out as readlif and Bio-Formats read it: XML header (UTF-16), then memory blocks
    (0x70 magic, 0x2A, int64 size, 0x2A, UTF-16 block id, data; x fastest, then z, t)."""
    import struct

    n_t, n_z, n_x = frames.shape
    xml = (
        '<LMSDataContainerHeader Version="2"><Element Name="exp"><Data><Experiment/></Data>'
        '<Memory Size="0" MemoryBlockID="MemBlock_0"/><Children><Element Name="xzt"><Data>'
        '<Image><ImageDescription><Channels><ChannelDescription DataType="0" ChannelTag="0" '
        'Resolution="8" BytesInc="0"/></Channels><Dimensions>'
        f'<DimensionDescription DimID="1" NumberOfElements="{n_x}" Origin="0" '
        f'Length="{dx_m * (n_x - 1)!r}" Unit="m" BytesInc="1"/>'
        f'<DimensionDescription DimID="3" NumberOfElements="{n_z}" Origin="4.41e-06" '
        f'Length="{dz_m * (n_z - 1)!r}" Unit="m" BytesInc="{n_x}"/>'
        f'<DimensionDescription DimID="4" NumberOfElements="{n_t}" Origin="0" '
        f'Length="{dt_s * (n_t - 1)!r}" Unit="s" BytesInc="{n_x * n_z}"/>'
        '</Dimensions></ImageDescription><Attachment Name="HardwareSetting">'
        '<ATLConfocalSettingDefinition ScanMode="xzt" FlipX="0" FlipY="1" '
        'IsInverseMicroscopeModel="1" NumericalAperture="0.85" RefractionIndex="1" '
        'ObjectiveName="HC PL FLUOTAR 40x/0.85"/></Attachment></Image></Data>'
        f'<Memory Size="{frames.size}" MemoryBlockID="MemBlock_1"/><Children/></Element>'
        '</Children></Element></LMSDataContainerHeader>')
    out = bytearray(b"\x70\x00\x00\x00" + struct.pack("<I", 0) + b"\x2a")
    out += struct.pack("<I", len(xml)) + xml.encode("utf-16-le")
    for block_id, data in (("MemBlock_0", b""), ("MemBlock_1", frames.astype(np.uint8).tobytes())):
        out += b"\x70\x00\x00\x00" + struct.pack("<I", 0) + b"\x2a" + struct.pack("<Q", len(data))
        out += b"\x2a" + struct.pack("<I", len(block_id)) + block_id.encode("utf-16-le") + data
    path.write_bytes(bytes(out))


def test_lif_through_readlif_on_a_minimal_written_file(tmp_path: Path) -> None:
    """Not a real Leica file (none could be fetched here): a LIF written to the layout
    readlif parses, read through the real readlif (dims X, Z, T; get_plane)."""
    pytest.importorskip("readlif")
    frames = np.random.default_rng(3).integers(0, 255, (4, 20, 30), dtype=np.uint8)
    p = tmp_path / "xzt.lif"
    _write_minimal_lif(p, frames, 0.1403e-6, 0.1403e-6, 0.53)
    s = load_stack(p)
    np.testing.assert_array_equal(s.frames, frames)
    assert s.pixel_size_x_m == pytest.approx(0.1403e-6, rel=1e-9)
    assert s.pixel_size_z_m == pytest.approx(0.1403e-6, rel=1e-9)
    np.testing.assert_allclose(s.frame_times_s, 0.53 * np.arange(4))
    assert s.orientation.flip_z and s.orientation.inverted_stand and not s.orientation.flip_x
    assert s.metadata["ScanMode"] == "xzt" and s.metadata["image_name"].endswith("xzt")
