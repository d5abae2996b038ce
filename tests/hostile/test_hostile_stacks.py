"""Hostile input, confocal stacks: a TIFF or HDF5 declaring a huge shape is refused before
allocating, and NaN / inf pixels in a float stack do not change the answer (issue 20)."""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path

import numpy as np
import pytest

from afmconfocal.io import load_stack
from afmconfocal.io.errors import SizeLimitError

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"


def _tiff_declaring(path: Path, width: int, length: int) -> Path:
    """A tiny uncompressed 8-bit TIFF whose IFD declares ``width`` × ``length`` pixels."""
    data_off, n_bytes = 8, 4096
    ifd_off = data_off + n_bytes
    tags = [(256, 4, 1, width), (257, 4, 1, length), (258, 3, 1, 8), (259, 3, 1, 1),
            (262, 3, 1, 1), (273, 4, 1, data_off), (277, 3, 1, 1), (278, 4, 1, length),
            (279, 4, 1, width * length if width * length < 2**32 else 2**32 - 1)]
    ifd = struct.pack("<H", len(tags)) + b"".join(
        struct.pack("<HHII", t, typ, n, v) if typ == 4 else struct.pack("<HHIHH", t, typ, n, v, 0)
        for t, typ, n, v in tags) + struct.pack("<I", 0)
    path.write_bytes(b"II*\x00" + struct.pack("<I", ifd_off) + b"\x00" * n_bytes + ifd)
    return path


def test_tiff_declaring_100000_squared_is_refused_before_allocating(tmp_path):
    p = _tiff_declaring(tmp_path / "huge.tif", 100_000, 100_000)
    assert p.stat().st_size < 8192
    with pytest.raises(SizeLimitError, match="10,000,000,000 bytes") as err:
        load_stack(p, pixel_size_x_m=1e-7, pixel_size_z_m=1e-7)
    assert err.value.path == str(p)


def test_tiff_declaring_more_than_it_holds(tmp_path, monkeypatch):
    p = _tiff_declaring(tmp_path / "big.tif", 3000, 3000)  # 9 MB in a 4 kB file
    with pytest.raises(SizeLimitError, match="file holds"):
        load_stack(p, pixel_size_x_m=1e-7, pixel_size_z_m=1e-7)


def test_hdf5_declaring_a_huge_dataset(tmp_path):
    h5py = pytest.importorskip("h5py")
    p = tmp_path / "huge.h5"
    with h5py.File(p, "w") as f:  # chunked and never written: a tiny file
        f.create_dataset("frames", shape=(1000, 100_000, 100_000), dtype="f4",
                         chunks=(1, 64, 64))
    with pytest.raises(SizeLimitError, match="/frames"):
        load_stack(p, pixel_size_x_m=1e-7, pixel_size_z_m=1e-7)


def test_array_cap_is_overridable(tmp_path, monkeypatch):
    monkeypatch.setenv("AFMCONFOCAL_MAX_ARRAY_BYTES", "1000")
    with pytest.raises(SizeLimitError, match="AFMCONFOCAL_MAX_ARRAY_BYTES"):
        load_stack(SAMPLE / "confocal_folding.tif")


def test_one_nan_pixel_gives_the_same_folds():
    """The sample folding stack as float, then with a NaN and an inf pixel: the same six
    folds, sizes and depths (before: every frame no_sphere / no_surface)."""
    from afmconfocal.confocal.pipeline import analyse_record

    st = load_stack(SAMPLE / "confocal_folding.tif")
    clean = st.frames.astype(np.float32)
    bad = clean.copy()
    bad[:, 5, 7] = np.nan
    bad[2, 20, 30] = np.inf
    bad[3, 64, 128] = -np.inf
    a = analyse_record(dataclasses.replace(st, frames=clean)).table
    b = analyse_record(dataclasses.replace(st, frames=bad)).table
    assert int(a.fold_detected.sum()) == int(b.fold_detected.sum()) >= 1
    np.testing.assert_array_equal(a.fold_detected, b.fold_detected)
    np.testing.assert_allclose(b.depth_m, a.depth_m, rtol=0, atol=5e-9)
    np.testing.assert_allclose(b.fold_size_m, a.fold_size_m, rtol=0, atol=5e-9)
    assert all("nonfinite_pixels" in f for f in b["flags"])
    assert not any("no_sphere" in f for f in b["flags"])


def test_fill_nonfinite_uses_the_neighbours():
    from afmconfocal.confocal.frames import fill_nonfinite

    f = np.arange(25, dtype=float).reshape(5, 5)
    g = f.copy()
    g[2, 2] = np.nan
    out, n = fill_nonfinite(g)
    assert n == 1 and out[2, 2] == pytest.approx(f[2, 2])  # mean of a linear ramp
    g[:] = np.nan
    g[0, 0] = 3.0
    out, n = fill_nonfinite(g)
    assert n == 24 and np.allclose(out, 3.0, rtol=1e-12)
    i = np.ones((3, 3), np.uint16)
    assert fill_nonfinite(i)[0] is i
