"""One registry recognises every instrument file, by content; discovery of a lab folder."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import tifffile

from afmconfocal.io import load_stack
from afmconfocal.io.errors import CorruptFileError, UnknownFormatError
from afmconfocal.io.registry import (
    FORMATS,
    detect_format,
    find_instrument_files,
    formats,
    reference_stack,
)

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"


def test_every_format_once_with_its_kind() -> None:
    assert [s.name for s in formats("curves")] == ["jpk-binary", "jpk-txt"]
    assert [s.name for s in formats("stack")] == ["tiff", "hdf5", "lif"]
    assert len({x for s in FORMATS for x in s.suffixes}) == sum(len(s.suffixes) for s in FORMATS)
    with pytest.raises(ValueError, match="unknown kind"):
        formats("movie")


def test_detect_by_content_not_suffix(tmp_path: Path) -> None:
    fake = tmp_path / "stack.tif"
    shutil.copy(SAMPLE / "indentation_hertz.jpk-force", fake)
    assert detect_format(fake).name == "jpk-binary"
    assert detect_format(SAMPLE / "confocal_folding.tif", "stack").name == "tiff"
    with pytest.raises(UnknownFormatError, match="not a confocal stack"):
        detect_format(fake, "stack")
    with pytest.raises(UnknownFormatError, match="not a confocal stack"):
        load_stack(fake)
    with pytest.raises(CorruptFileError, match="cannot read file .no such file"):
        load_stack(tmp_path / "absent.tif")


def test_discovery_of_a_lab_folder(tmp_path: Path) -> None:
    day = tmp_path / "day1"
    day.mkdir()
    shutil.copy(SAMPLE / "indentation_hertz.jpk-force", day / "a.jpk-force")
    shutil.copy(SAMPLE / "indentation_hertz.jpk-force", day / "b.jpk-nt-force")
    (day / "damaged.jpk-force").write_bytes(b"not a zip")
    (day / "notes.txt").write_text("not an export\n")
    (day / "export.txt").write_text("# TEXT EXPORT\n# units: m N\n1 2\n")
    (day / "truth.json").write_text("{}")
    tifffile.imwrite(day / "s.ome.tiff", np.zeros((2, 4, 5), np.uint8))
    out = tmp_path / "out"
    out.mkdir()
    tifffile.imwrite(out / "old.tif", np.zeros((2, 4, 5), np.uint8))
    found = {p.name: kind for p, kind in find_instrument_files(tmp_path, exclude=out)}
    assert found == {"a.jpk-force": "curves", "b.jpk-nt-force": "curves",
                     "damaged.jpk-force": "curves", "export.txt": "curves",
                     "s.ome.tiff": "stack"}
    assert [p.name for p, _ in find_instrument_files(tmp_path)][-1] == "old.tif"
    # a single file is always kept, so that its loader says what is wrong with it
    assert find_instrument_files(day / "notes.txt") == [(day / "notes.txt", "curves")]
    assert find_instrument_files(day / "s.ome.tiff") == [(day / "s.ome.tiff", "stack")]


def test_a_reference_stack_belongs_to_its_stack(tmp_path: Path) -> None:
    """``X.reference.tif`` beside ``X.tif`` is the pre-contact reference of X, not a stack of
    its own; without its stack it is a stack like any other."""
    frames = np.zeros((2, 4, 5), np.uint8)
    for name in ("x.tif", "x.reference.tif", "lone.reference.tif"):
        tifffile.imwrite(tmp_path / name, frames)
    found = {p.name: kind for p, kind in find_instrument_files(tmp_path)}
    assert found == {"x.tif": "stack", "x.reference.tif": "reference",
                     "lone.reference.tif": "stack"}
    assert reference_stack(tmp_path / "x.tif") == tmp_path / "x.reference.tif"
    assert reference_stack(tmp_path / "y.tif") is None
    # named on its own, a reference is read as a stack (its loader decides)
    assert find_instrument_files(tmp_path / "x.reference.tif") == [
        (tmp_path / "x.reference.tif", "stack")]
