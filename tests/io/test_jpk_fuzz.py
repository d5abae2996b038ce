"""Property-based tests: damaged zips, headers and text exports raise only documented errors."""

from __future__ import annotations

import io
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import afmconfocal
from afmconfocal.io import LoaderError
from afmconfocal.io.jpk import WriterCurve, WriterSegment, write_jpk_force, write_jpk_text

FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


def _exercise(path: Path) -> None:
    """Load and touch everything; only LoaderError subclasses may escape."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for allow in (False, True):
            try:
                curves = afmconfocal.load(path, allow_truncated=allow)
                for curve in curves:
                    for seg in curve.segments:
                        _ = seg.settings, seg.time
                        for name in seg.channel_names:
                            for slot in (None, *seg.slots(name), "force", "nominal"):
                                try:
                                    seg.channel(name, slot)
                                except LoaderError:
                                    pass
            except LoaderError as exc:
                assert exc.path == str(path)


@pytest.fixture(scope="module")
def valid_file(tmp_path_factory) -> bytes:
    n = 64
    z = np.linspace(0, 2e-6, n)
    ext = {"vDeflection": 1e-9 * z / 2e-6, "hDeflection": np.sin(z * 1e6), "height": 50e-6 - z,
           "measuredHeight": 52e-6 - z}
    ret = {k: v[::-1].copy() for k, v in ext.items()}
    pause = {k: np.full(8, v[-1]) for k, v in ext.items()}
    wc = WriterCurve([WriterSegment("extend", 0.5, ext), WriterSegment("pause", 0.1, pause),
                      WriterSegment("retract", 0.5, ret)], spring_constant=0.1, sensitivity=5e-8)
    path = write_jpk_force(tmp_path_factory.mktemp("fuzz") / "valid.jpk-force", wc)
    return path.read_bytes()


@FUZZ
@given(data=st.data())
def test_truncated_and_flipped_zip(tmp_path, valid_file, data):
    blob = bytearray(valid_file)
    cut = data.draw(st.integers(0, len(blob)), label="truncate at")
    blob = blob[:cut]
    for _ in range(data.draw(st.integers(0, 8), label="flips")):
        if blob:
            i = data.draw(st.integers(0, len(blob) - 1))
            blob[i] = data.draw(st.integers(0, 255))
    path = tmp_path / "damaged.jpk-force"
    path.write_bytes(bytes(blob))
    _exercise(path)


def _rewrite(valid: bytes, mutate) -> bytes:
    src = zipfile.ZipFile(io.BytesIO(valid))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info.filename)
            new = mutate(info.filename, data)
            if new is not None:
                dst.writestr(info.filename, new)
    return out.getvalue()


@FUZZ
@given(data=st.data())
def test_damaged_properties(tmp_path, valid_file, data):
    names = [n for n in zipfile.ZipFile(io.BytesIO(valid_file)).namelist()
             if n.endswith(".properties") or n.endswith(".dat")]
    target = data.draw(st.sampled_from(names), label="entry")
    action = data.draw(st.sampled_from(["drop", "garble-values", "drop-lines", "bytes",
                                        "truncate"]), label="action")
    rnd = data.draw(st.randoms(use_true_random=False))

    def mutate(name: str, blob: bytes) -> bytes | None:
        if name != target:
            return blob
        if action == "drop":
            return None
        if action == "truncate":
            return blob[: rnd.randrange(len(blob) + 1)]
        if action == "bytes":
            return bytes(rnd.randrange(256) for _ in range(rnd.randrange(200)))
        lines = blob.decode("latin-1").splitlines()
        if action == "drop-lines":
            lines = [ln for ln in lines if rnd.random() > 0.3]
        else:
            junk = ["", "NaN", "-1", "abc", "1e400", "99999999999999", "\\u00zz", "=", "\x00"]
            lines = [ln.split("=")[0] + "=" + rnd.choice(junk) if rnd.random() < 0.3 else ln
                     for ln in lines]
        return "\n".join(lines).encode("latin-1")

    path = tmp_path / "damaged.jpk-force"
    path.write_bytes(_rewrite(valid_file, mutate))
    _exercise(path)


@FUZZ
@given(data=st.data())
def test_damaged_text_export(tmp_path, valid_file, data):
    src = tmp_path / "src.jpk-force"
    src.write_bytes(valid_file)
    txt = write_jpk_text(tmp_path / "export.txt", afmconfocal.load(src)).read_text("latin-1")
    lines = txt.splitlines()
    rnd = data.draw(st.randoms(use_true_random=False))
    for _ in range(data.draw(st.integers(1, 6))):
        i = rnd.randrange(len(lines))
        choice = rnd.randrange(4)
        if choice == 0:
            del lines[i]
        elif choice == 1:
            lines[i] = lines[i][: rnd.randrange(len(lines[i]) + 1)]
        elif choice == 2:
            lines[i] = lines[i] + " x1"
        else:
            lines.insert(i, "# segmentIndex: " + rnd.choice(["", "7", "a"]))
    path = tmp_path / "damaged.txt"
    path.write_text("\n".join(lines), encoding="latin-1")
    _exercise(path)


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04", b"PK\x05\x06" + b"\x00" * 18,
                                     b"not a zip at all", b"\x00\x01\x02"])
def test_degenerate_files(tmp_path, content):
    path = tmp_path / "x.jpk-force"
    path.write_bytes(content)
    with pytest.raises(LoaderError) as err:
        afmconfocal.load(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("count", ["99999999999999", "-1", str(2**31 + 1)])
def test_implausible_segment_point_count_is_a_corrupt_file(tmp_path, valid_file, count):
    """A segment header whose ``num-points`` is garbage (the fuzz test drew 1e14, and
    ``Segment.time`` then tried to allocate 728 TiB) is a CorruptFileError when the
    curve is built, naming the file and the header."""
    def mutate(name: str, blob: bytes) -> bytes:
        if name != "segments/2/segment-header.properties":
            return blob
        return blob.replace(b"force-segment-header.num-points=64",
                            b"force-segment-header.num-points=" + count.encode())

    path = tmp_path / "bad-count.jpk-force"
    path.write_bytes(_rewrite(valid_file, mutate))
    with pytest.raises(LoaderError, match=r"segments/2/segment-header\.properties: implausible "
                                          r"point count") as err:
        afmconfocal.load(path)[0]  # curves are built on first access
    assert err.value.path == str(path)
    ok = tmp_path / "ok.jpk-force"
    ok.write_bytes(valid_file)
    assert [len(s.time) for s in afmconfocal.load(ok)[0].segments] == [64, 8, 64]
