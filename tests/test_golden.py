"""The golden-file comparison accepts a CPU's last-digit rounding and nothing more."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
import tifffile
from golden import assert_same_file


def _zip(path: Path, header: str, counts: np.ndarray) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("header.properties", header)
        z.writestr("segments/0/channels/x.dat", counts.astype(">i4").tobytes())
    return path


def test_text_numbers_within_tolerance(tmp_path: Path) -> None:
    old = tmp_path / "old.json"
    old.write_text('{"max_force_N": 4.0055306333269857e-07, "n": 3, "name": "a1"}')
    new = tmp_path / "new.json"
    new.write_text('{"max_force_N": 4.005530633326994e-07, "n": 3, "name": "a1"}')
    assert_same_file(new, old)  # the two CPUs of the issue: 2e-15 relative
    for changed in ('{"max_force_N": 4.0055306e-07, "n": 3, "name": "a1"}',
                    '{"max_force_N": 4.0055306333269857e-07, "n": 4, "name": "a1"}',
                    '{"max_force_N": 4.0055306333269857e-07, "n": 3, "name": "b1"}',
                    '{"max_force_N": 4.0055306333269857e-07, "n": 3}'):
        new.write_text(changed)
        with pytest.raises(AssertionError):
            assert_same_file(new, old)


def test_jpk_zip_members(tmp_path: Path) -> None:
    counts = np.arange(-50, 50) * 1000
    old = _zip(tmp_path / "old.jpk-force", "a.start=0.011291488267273962\n", counts)
    bumped = counts.copy()
    bumped[7] += 1
    assert_same_file(_zip(tmp_path / "n1.jpk-force", "a.start=0.011291488267273960\n", bumped),
                     old)
    bumped[7] += 1
    with pytest.raises(AssertionError, match="counts"):
        assert_same_file(_zip(tmp_path / "n2.jpk-force", "a.start=0.011291488267273962\n",
                              bumped), old)
    with pytest.raises(AssertionError, match="header"):
        assert_same_file(_zip(tmp_path / "n3.jpk-force", "a.stop=0.011291488267273962\n",
                              counts), old)


def test_tiff_pixels_and_description(tmp_path: Path) -> None:
    frames = np.arange(2 * 8 * 9, dtype=np.uint16).reshape(2, 8, 9)
    old, new = tmp_path / "old.tif", tmp_path / "new.tif"
    tifffile.imwrite(old, frames, imagej=True, resolution=(1e6 / 0.2, 1e6 / 0.2))
    one = frames.copy()
    one[1, 3, 4] += 1
    tifffile.imwrite(new, one, imagej=True, resolution=(1e6 / 0.2, 1e6 / 0.2))
    assert_same_file(new, old)
    one[1, 3, 4] += 1
    tifffile.imwrite(new, one, imagej=True, resolution=(1e6 / 0.2, 1e6 / 0.2))
    with pytest.raises(AssertionError, match="counts"):
        assert_same_file(new, old)
