"""Compare a regenerated file with its committed twin as data, not as bytes.

Generated sample files hold floats computed by numpy's vectorised transcendental functions, whose
last digit differs between CPUs (SIMD paths), so a byte comparison passes only on the machine that
generated them. Here numbers in text (JSON, headers, tables, ImageJ descriptions) agree to a stated
relative tolerance, integers stored in binary (JPK ``integer-data``, TIFF pixels) to one count, and
everything else that is exact (names, keys, words, shapes, dtypes) is compared exactly.
"""

from __future__ import annotations

import io
import math
import re
import zipfile
from pathlib import Path

import numpy as np

#: Relative tolerance for floats written as text.
RTOL = 1e-12
#: Largest difference of a stored integer (JPK data counts, pixel values) in counts.
COUNTS = 1

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?(?:inf|nan)\b")


def _close(a: str, b: str, rtol: float) -> bool:
    if a == b:
        return True
    x, y = float(a), float(b)
    if math.isnan(x) and math.isnan(y):
        return True
    return math.isclose(x, y, rel_tol=rtol, abs_tol=1e-300)


def assert_same_text(new: str, old: str, where: str, rtol: float = RTOL) -> None:
    """Text equal word for word, each number within ``rtol`` of its twin."""
    words_new, words_old = _NUMBER.split(new), _NUMBER.split(old)
    nums_new, nums_old = _NUMBER.findall(new), _NUMBER.findall(old)
    assert words_new == words_old, f"{where}: the text differs outside its numbers"
    assert len(nums_new) == len(nums_old), f"{where}: a different count of numbers"
    for i, (a, b) in enumerate(zip(nums_new, nums_old, strict=True)):
        assert _close(a, b, rtol), f"{where}: number {i} is {a}, committed {b}"


def assert_same_counts(new: np.ndarray, old: np.ndarray, where: str,
                       counts: int = COUNTS) -> None:
    """Integer arrays of one shape and dtype, each value within ``counts``."""
    assert new.dtype == old.dtype and new.shape == old.shape, f"{where}: shape or dtype"
    diff = np.abs(new.astype(np.int64) - old.astype(np.int64))
    assert int(diff.max(initial=0)) <= counts, f"{where}: differs by {diff.max()} counts"


def _assert_same_zip(new: Path, old: Path) -> None:
    with zipfile.ZipFile(new) as zn, zipfile.ZipFile(old) as zo:
        names = zn.namelist()
        assert names == zo.namelist(), f"{new.name}: different members"
        for name in names:
            a, b = zn.read(name), zo.read(name)
            if a == b:
                continue
            where = f"{new.name}:{name}"
            if name.endswith(".dat"):  # the writer stores big-endian integer-data
                assert len(a) == len(b) and len(a) % 4 == 0, f"{where}: size"
                assert_same_counts(np.frombuffer(a, ">i4"), np.frombuffer(b, ">i4"), where)
            else:
                assert_same_text(a.decode("utf-8"), b.decode("utf-8"), where)


def _assert_same_tiff(new: Path, old: Path) -> None:
    import tifffile

    with tifffile.TiffFile(new) as tn, tifffile.TiffFile(old) as to:
        assert len(tn.pages) == len(to.pages), f"{new.name}: page count"
        for i, (pn, po) in enumerate(zip(tn.pages, to.pages, strict=True)):
            tags_n = {t.name: t.value for t in pn.tags.values()}
            tags_o = {t.name: t.value for t in po.tags.values()}
            assert tags_n.keys() == tags_o.keys(), f"{new.name} page {i}: tags"
            for key, value in tags_n.items():
                if key in ("StripOffsets", "TileOffsets"):
                    continue
                if isinstance(value, str):
                    assert_same_text(value, tags_o[key], f"{new.name} page {i} {key}")
                else:
                    assert value == tags_o[key], f"{new.name} page {i} {key}"
        assert_same_counts(tn.asarray(), to.asarray(), new.name)


def assert_same_file(new: Path, old: Path) -> None:
    """Assert that ``new`` holds the same data as the committed ``old``.

    JPK zips member by member (headers as text, ``.dat`` data within one count), TIFF stacks page
    by page (tags, descriptions, pixels within one count), anything else as text.
    """
    new, old = Path(new), Path(old)
    assert old.is_file(), f"{old} missing: run `afmconfocal synth`"
    if new.read_bytes() == old.read_bytes():
        return
    if zipfile.is_zipfile(io.BytesIO(old.read_bytes())):
        _assert_same_zip(new, old)
    elif new.suffix.lower() in (".tif", ".tiff"):
        _assert_same_tiff(new, old)
    else:
        assert_same_text(new.read_text(encoding="utf-8"), old.read_text(encoding="utf-8"),
                         new.name)
