"""The fast zip reader against the standard library."""

from __future__ import annotations

import zipfile

import pytest

from afmconfocal.io.jpk.zipdir import FastZip


def _same(path):
    ref = zipfile.ZipFile(path)
    fz = FastZip(str(path))
    assert fz.namelist() == ref.namelist()
    for name in ref.namelist():
        assert fz.read(name) == ref.read(name)
    fz.close()


def test_real_files(jpk_dir):
    for path in sorted(jpk_dir.glob("*.jpk-*")):
        _same(path)


@pytest.mark.parametrize("compression", [zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED])
def test_zip64_and_deflate(tmp_path, compression):
    path = tmp_path / "z.zip"
    with zipfile.ZipFile(path, "w", compression=compression) as zf:
        for i in range(300):
            with zf.open(f"index/{i}/segments/0/channels/v.dat", "w", force_zip64=True) as fh:
                fh.write(bytes(range(256)) * (i % 7 + 1))
        zf.writestr("header.properties", "type=force-scan-map\n")
        zf.writestr("nämé/ü.txt", "unicode names")
    _same(path)


def test_corruption_is_detected(tmp_path):
    path = tmp_path / "z.zip"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("a.dat", b"0123456789" * 100)
    blob = bytearray(path.read_bytes())
    blob[40] ^= 0xFF  # inside the data of a.dat
    path.write_bytes(bytes(blob))
    fz = FastZip(str(path))
    with pytest.raises(zipfile.BadZipFile, match="CRC"):
        fz.read("a.dat")
    path.write_bytes(bytes(blob[:-30]))  # end record cut
    with pytest.raises(zipfile.BadZipFile):
        FastZip(str(path))
