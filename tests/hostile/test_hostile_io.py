"""Hostile input, loaders: NaN grids, zip bombs, huge declared sizes, header counts that
disagree with the data, stray zip members, and the project's own files read back by
their loaders (and afmformats) including the time channel (issue 20)."""

from __future__ import annotations

import json
import struct
import tracemalloc
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

import afmconfocal
from afmconfocal.cli import main as cli_main
from afmconfocal.io import LoaderError
from afmconfocal.io.errors import CorruptFileError, HeaderMismatchWarning, SizeLimitError
from afmconfocal.io.jpk import WriterCurve, WriterSegment, write_jpk_force, write_jpk_force_map

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"
N = 64


def _curve() -> WriterCurve:
    z = np.linspace(0, 2e-6, N)
    ext = {"vDeflection": 1e-9 * z / 2e-6, "height": 50e-6 - z, "measuredHeight": 52e-6 - z}
    ret = {k: v[::-1].copy() for k, v in ext.items()}
    return WriterCurve([WriterSegment("extend", 0.5, ext), WriterSegment("retract", 0.5, ret)],
                       spring_constant=0.1, sensitivity=5e-8)


def _members(path: Path) -> list[tuple[str, bytes]]:
    with zipfile.ZipFile(path) as zf:
        return [(i.filename, zf.read(i)) for i in zf.infolist()]


def _rewrite(path: Path, members, *, deflate: bool = False) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED) as zf:
        for name, data in members:
            zf.writestr(name, data)
    return path


def _edit(path: Path, member: str, old: str, new: str) -> Path:
    ms = [(n, d.replace(old.encode(), new.encode()) if n == member else d)
          for n, d in _members(path)]
    assert any(n == member and new.encode() in d for n, d in ms), (member, old)
    return _rewrite(path, ms)


def _set_central_size(path: Path, member: str, usize: int) -> None:
    """Patch a member's declared uncompressed size in the central directory."""
    raw = bytearray(path.read_bytes())
    name = member.encode()
    pos = raw.find(b"PK\x01\x02")
    while pos >= 0:
        n = struct.unpack_from("<H", raw, pos + 28)[0]
        if raw[pos + 46:pos + 46 + n] == name:
            struct.pack_into("<I", raw, pos + 24, usize)
            path.write_bytes(bytes(raw))
            return
        pos = raw.find(b"PK\x01\x02", pos + 4)
    raise AssertionError(member)


@pytest.fixture
def nan_map(tmp_path) -> Path:
    curves = []
    for i in range(4):
        c = _curve()
        c.position_index = i
        curves.append(c)
    p = write_jpk_force_map(tmp_path / "lab" / "nan.jpk-force-map", curves, grid_shape=(2, 2),
                            grid_size=(1e-6, 1e-6))
    return _edit(p, "header.properties", "grid.ilength=2", "grid.ilength=NaN")


@pytest.mark.parametrize("value", ["NaN", "Infinity", "-3", "2.5"])
def test_map_with_a_bad_grid_length_names_file_and_key(tmp_path, value):
    curves = [_curve() for _ in range(4)]
    for i, c in enumerate(curves):
        c.position_index = i
    p = write_jpk_force_map(tmp_path / "m.jpk-force-map", curves, grid_shape=(2, 2),
                            grid_size=(1e-6, 1e-6))
    _edit(p, "header.properties", "grid.ilength=2", f"grid.ilength={value}")
    with pytest.raises(CorruptFileError, match="grid.ilength") as err:
        afmconfocal.load(p)
    assert err.value.path == str(p)


def test_info_on_a_nan_grid_is_a_clear_error(nan_map, capsys):
    assert cli_main(["info", str(nan_map)]) == 1
    err = capsys.readouterr().err
    assert str(nan_map) in err and "grid.ilength" in err and "Traceback" not in err


def test_batch_goes_on_past_a_nan_grid_and_names_it(nan_map, tmp_path, capsys):
    good = write_jpk_force(nan_map.parent / "good.jpk-force", _curve())
    rc = cli_main(["batch", str(nan_map.parent), "--out", str(tmp_path / "out"), "--quiet",
                   "--no-plots", "--jobs", "1", "--radius", "8.5e-6"])
    assert rc == 1
    import pandas as pd

    t = pd.read_csv(tmp_path / "out" / "curves.csv", keep_default_na=False)
    bad = t[t.file == str(nan_map)]
    assert len(bad) == 1 and "grid.ilength" in bad.error.iloc[0]
    ok = t[t.file == str(good)]  # a non-adhesive approach/retract: an indentation curve
    assert len(ok) == 1 and ok.kind.iloc[0] == "indentation" and ok.error.iloc[0] == ""


def test_batch_catches_whatever_a_file_raises(tmp_path, monkeypatch):
    """IndexError, MemoryError, ...: the file's row names the error, the batch goes on."""
    from afmconfocal.workflow import batch

    lab = tmp_path / "lab"
    lab.mkdir()
    for name in ("a.jpk-force", "b.jpk-force", "c.jpk-force"):
        write_jpk_force(lab / name, _curve())
    real = batch._scan_curve
    boom = {"a.jpk-force": IndexError("index 7 is out of bounds"), "b.jpk-force": MemoryError()}

    def flaky(scan, curve, i, path, *a):
        if path.name in boom:
            raise boom[path.name]
        return real(scan, curve, i, path, *a)

    monkeypatch.setattr(batch, "_scan_curve", flaky)
    s = batch.run_batch(lab, tmp_path / "out", radius=8.5e-6, progress=False, plots=False)
    import pandas as pd

    t = pd.read_csv(s.table, keep_default_na=False).set_index("file")
    assert "IndexError: index 7" in t.loc[str(lab / "a.jpk-force"), "error"]
    assert t.loc[str(lab / "b.jpk-force"), "error"] == "MemoryError"
    assert t.loc[str(lab / "c.jpk-force"), "error"] == ""
    assert s.failed == [str(lab / "a.jpk-force"), str(lab / "b.jpk-force")]


def test_member_declaring_size_0_does_not_inflate(tmp_path):
    """A deflated member of 20 MB of zeros declaring 0 bytes: refused after inflating at
    most 1 byte (before: inflated without limit)."""
    p = write_jpk_force(tmp_path / "x.jpk-force", _curve())
    member = "segments/0/channels/vDeflection.dat"
    ms = [(n, b"\0" * 20_000_000 if n == member else d) for n, d in _members(p)]
    _rewrite(p, ms, deflate=True)
    _set_central_size(p, member, 0)
    (curve,) = afmconfocal.load(p)
    tracemalloc.start()
    try:
        with pytest.raises(LoaderError):
            curve.segments[0].channel("vDeflection")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000


def test_member_declaring_more_than_deflate_can_give(tmp_path):
    p = write_jpk_force(tmp_path / "x.jpk-force", _curve())
    _rewrite(p, _members(p), deflate=True)
    member = "segments/0/channels/vDeflection.dat"
    _set_central_size(p, member, 500_000_000)  # 500 MB (under the cap) from a few bytes
    (curve,) = afmconfocal.load(p)
    with pytest.raises(SizeLimitError, match="more than deflate"):
        curve.segments[0].channel("vDeflection")


def test_member_cap_is_overridable(tmp_path, monkeypatch):
    p = write_jpk_force(tmp_path / "x.jpk-force", _curve())
    (curve,) = afmconfocal.load(p)
    assert len(curve.segments[0].channel("vDeflection")) == N
    (curve,) = afmconfocal.load(p)  # headers read; the channel (256 bytes) not yet
    monkeypatch.setenv("AFMCONFOCAL_MAX_MEMBER_BYTES", "100")
    with pytest.raises(SizeLimitError, match="AFMCONFOCAL_MAX_MEMBER_BYTES"):
        curve.segments[0].channel("vDeflection")


def test_raster_channel_count_follows_the_data(tmp_path):
    """A raster channel declaring 2e8 points beside 64-point data channels: 64 points and
    a warning (before: 1.6 GB allocated)."""
    p = write_jpk_force(tmp_path / "x.jpk-force", _curve())
    _edit(p, "segments/0/segment-header.properties", f"channel.time.data.num-points={N}",
          "channel.time.data.num-points=200000000")
    (curve,) = afmconfocal.load(p)
    with pytest.warns(HeaderMismatchWarning, match="200000000"):
        t = curve.segments[0].channel("time")
    assert len(t) == N
    np.testing.assert_allclose(np.diff(t), 0.5 / N, rtol=1e-9)


def test_num_points_0_with_data_gives_a_consistent_time_axis(tmp_path):
    p = write_jpk_force(tmp_path / "x.jpk-force", _curve())
    seg = "segments/0/segment-header.properties"
    with zipfile.ZipFile(p) as zf:
        text = zf.read(seg).decode("latin-1")
    old = f"force-segment-header.num-points={N}"
    assert old in text
    _edit(p, seg, old, "force-segment-header.num-points=0")
    (curve,) = afmconfocal.load(p)
    s0 = curve.segments[0]
    f = s0.channel("vDeflection")
    assert len(s0.time) == len(f) == N
    np.testing.assert_allclose(s0.time, (np.arange(N) + 0.5) * 0.5 / N, rtol=1e-9)


def test_text_export_with_a_wrong_header_count(tmp_path):
    from afmconfocal.io.jpk import write_jpk_text

    (curve,) = afmconfocal.load(write_jpk_force(tmp_path / "x.jpk-force", _curve()))
    txt = write_jpk_text(tmp_path / "x.txt", [curve])
    txt.write_text(txt.read_text().replace(f"# recorded-num-points: {N}",
                                           f"# recorded-num-points: {4 * N}", 1))
    with pytest.warns(HeaderMismatchWarning, match="recorded-num-points"):
        (c,) = afmconfocal.load(txt)
        s0 = c.segments[0]
    d = s0.settings.duration
    assert len(s0.time) == N
    np.testing.assert_allclose(s0.time[-1], (N - 0.5) * d / N, rtol=1e-9)  # rows, not header


def test_stray_member_in_a_jpk_zip_warns(tmp_path):
    p = write_jpk_force(tmp_path / "x.jpk-force", _curve())
    ms = _members(p) + [("segments/0/channels/junk.dat", b"\x00" * 10),
                        ("segments/9/readme.txt", b"hello")]
    _rewrite(p, ms)
    with pytest.warns(HeaderMismatchWarning):
        (curve,) = afmconfocal.load(p)
        assert curve.kinds == ("extend", "retract")
        assert "junk" not in curve.segments[0].channel_names
    assert len(curve.segments[0].channel("vDeflection")) == N


# -- the project's own files ----------------------------------------------------------------
OWN_JPK = sorted(p.name for p in SAMPLE.iterdir() if p.name.endswith((".jpk-force",
                                                                      ".jpk-force-map")))


@pytest.mark.parametrize("name", OWN_JPK)
def test_own_jpk_files_read_back_with_time(name, capsys):
    """Every JPK file the project ships reads back fully, the time channel included,
    with no numpy reprs in its headers, and ``afmconfocal info`` works on it."""
    path = SAMPLE / name
    with zipfile.ZipFile(path) as zf:
        for m in zf.namelist():
            if m.endswith(".properties"):
                assert b"np." not in zf.read(m), m
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for curve in afmconfocal.load(path):
            for seg in curve.segments:
                t = seg.channel("time")
                assert len(t) == seg.num_points == len(seg.time)
                np.testing.assert_allclose(t, seg.time, rtol=1e-9, atol=1e-12)
                for c in seg.channel_names:
                    assert np.all(np.isfinite(seg.channel(c)))
    assert cli_main(["info", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out.splitlines()[0])
    assert all(s["notes"] == [] for c in d["curves"] for s in c["segments"])


@pytest.mark.parametrize("name", OWN_JPK)
def test_own_jpk_files_read_by_afmformats(name):
    """afmformats reads approach/retract curves (and maps); it refuses other segment
    patterns by design (friction loops, lateral tests, constant-height pauses), which
    must then be that refusal, not a failure to parse our headers."""
    afmformats = pytest.importorskip("afmformats", reason="afmformats (test extra) not installed")
    from afmformats.formats.fmt_jpk.jpk_reader import JPKReader

    ours = afmconfocal.load(SAMPLE / name)
    if any(c.kinds != ("extend", "retract") for c in ours):
        with pytest.raises(ValueError, match="segments|pause"):
            JPKReader(SAMPLE / name).get_metadata(index=0)
        return
    theirs = afmformats.load_data(SAMPLE / name)
    assert len(theirs) == len(ours)
    for t, c in zip(theirs, ours, strict=True):
        force = np.concatenate([s.channel("vDeflection", "force") for s in c.segments])
        np.testing.assert_allclose(t["force"], force, rtol=1e-12, atol=1e-18)
        n = sum(s.num_points for s in c.segments)
        assert len(t["time"]) == n and np.all(np.isfinite(t["time"]))
        seg0 = c.segments[0]  # afmformats: i*dt; JPK and afmconfocal: bin centres
        dt = seg0.settings.duration / seg0.num_points
        np.testing.assert_allclose(seg0.time - t["time"][:seg0.num_points], dt / 2, rtol=1e-9)


def test_own_stacks_and_tables_read_back():
    from afmconfocal.io import load_stack
    from afmconfocal.rheology import read_rheology

    for tif in sorted(SAMPLE.glob("*.tif")):
        st = load_stack(tif)
        assert st.n_frames >= 1 and st.pixel_size_x_m > 0
    data = read_rheology(SAMPLE / "rheology_sylgard60.tsv")
    assert len(data.omega) > 5 if hasattr(data, "omega") else data is not None


def test_readme_states_the_caps():
    from afmconfocal.io import limits

    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    assert "| inflated size of one JPK zip member | 1 GiB | " \
           "`AFMCONFOCAL_MAX_MEMBER_BYTES` |" in text
    assert "| one array: a stack (TIFF, HDF5), a raster channel | 4 GiB | " \
           "`AFMCONFOCAL_MAX_ARRAY_BYTES` |" in text
    assert "| data rows of a rheology table | 100 000 | `AFMCONFOCAL_MAX_TABLE_ROWS` |" in text
    assert limits.DEFAULTS == {"member_bytes": 2**30, "array_bytes": 4 * 2**30,
                               "table_rows": 100_000}
    assert set(limits.ENV.values()) == {"AFMCONFOCAL_MAX_MEMBER_BYTES",
                                        "AFMCONFOCAL_MAX_ARRAY_BYTES",
                                        "AFMCONFOCAL_MAX_TABLE_ROWS"}


def test_time_axis_never_allocates_a_damaged_header_count(tmp_path):
    """num-points 2^31 with every channel unreadable: no time axis, not 16 GB (found by
    the property-based test; before, Segment.time fell back to the header count)."""
    p = write_jpk_force(tmp_path / "x.jpk-force", _curve())
    seg = "segments/0/segment-header.properties"
    p = _edit(p, seg, f"force-segment-header.num-points={N}",
              "force-segment-header.num-points=2147483648")
    for c in ("vDeflection", "height", "measuredHeight"):
        p = _edit(p, seg, f"channel.{c}.data.num-points={N}", f"channel.{c}.data.num-points=NaN")
    (curve,) = afmconfocal.load(p)
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t = curve.segments[0].time
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000 and len(t) in (0, N)


def test_stray_index_folder_in_a_map_is_not_a_curve(tmp_path):
    src = SAMPLE / "map_4x4_tilted.jpk-force-map"
    p = _rewrite(tmp_path / "m.jpk-force-map", _members(src) + [("index/99/readme.txt", b"hi")])
    with pytest.warns(HeaderMismatchWarning, match="index/99"):
        cl = afmconfocal.load(p)
    with cl:
        assert len(cl) == 16 and all(c.kinds == ("extend", "retract") for c in cl)


def _read_back(path: Path) -> int:
    """Read every curve of ``path`` with the time channel; returns the points read."""
    total = 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with afmconfocal.load(path) as cl:
            for curve in cl:
                for seg in curve.segments:
                    t = seg.time
                    assert len(t) == seg.num_points and np.all(np.diff(t) > 0)
                    for c in seg.channel_names:
                        v = seg.channel(c)
                        assert len(v) == len(t) and np.all(np.isfinite(v)), c
                    total += len(t)
    return total


def test_every_file_the_generators_write_reads_back(tmp_path, capsys):
    """A fresh virtual lab (another seed than sample_data) and text exports of its JPK
    files: read back by the project's loaders, time channel included, and by info."""
    from afmconfocal.io import load_stack
    from afmconfocal.io.jpk import write_jpk_text
    from afmconfocal.rheology import read_rheology
    from afmconfocal.synth import run_generators

    written = run_generators(tmp_path / "lab", None, seed=7)
    jpk = [p for p in written if p.name.endswith((".jpk-force", ".jpk-force-map"))]
    assert len(jpk) >= 10
    for p in jpk:
        n = _read_back(p)
        with afmconfocal.load(p) as cl:
            txt = write_jpk_text(tmp_path / "exports" / (p.name + ".txt"), list(cl))
        assert _read_back(txt) == n
        assert cli_main(["info", str(p), str(txt)]) == 0, capsys.readouterr().err
    for p in written:
        if p.suffix in (".tif", ".tiff", ".h5"):
            assert load_stack(p).n_frames >= 1
        elif p.suffix == ".tsv" or (p.suffix == ".csv" and not p.name.endswith(".frames.csv")):
            assert read_rheology(p).n > 5  # (a stack's frames.csv is its per-frame truth)


def test_batch_goes_on_when_a_file_kills_its_worker(tmp_path, monkeypatch):
    """A file whose analysis kills the worker process (the OOM killer, say): that file's
    row says so, the others are analysed (before: BrokenProcessPool ended the batch)."""
    import os

    import pandas as pd

    from afmconfocal.workflow import batch

    lab = tmp_path / "lab"
    lab.mkdir()
    for name in ("a.jpk-force", "b.jpk-force", "c.jpk-force", "d.jpk-force"):
        write_jpk_force(lab / name, _curve())
    real = batch._scan_curves

    def killer(path, *a):
        if path.name == "b.jpk-force":
            os._exit(9)  # the worker dies without a word
        return real(path, *a)

    monkeypatch.setattr(batch, "_scan_curves", killer)  # inherited by forked workers
    s = batch.run_batch(lab, tmp_path / "out", radius=8.5e-6, progress=False, plots=False,
                        jobs=2)
    t = pd.read_csv(s.table, keep_default_na=False).set_index("file")
    assert "worker process died" in t.loc[str(lab / "b.jpk-force"), "error"]
    for ok in ("a", "c", "d"):
        assert t.loc[str(lab / f"{ok}.jpk-force"), "error"] == ""
    assert s.failed == [str(lab / "b.jpk-force")]
