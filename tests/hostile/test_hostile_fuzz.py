"""Property-based hostile input, one test per input kind: JPK header counts and declared
sizes, confocal stacks, rheology tables and CLI number flags. Each example must end, within
a time limit and a memory cap, in a result or a documented error (never a traceback), and
the CLI in its documented exit code (issue 20, acceptance). Kept small: the whole suite
must stay fast."""

from __future__ import annotations

import contextlib
import math
import signal
import struct
import tracemalloc
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import afmconfocal
from afmconfocal.cli import main as cli_main
from afmconfocal.io import LoaderError
from afmconfocal.io.jpk import WriterCurve, WriterSegment, write_jpk_force

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"
FAST = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
#: Memory a hostile example may allocate (Python heap, tracemalloc), bytes.
MEMORY_CAP = 64 * 2**20
TIME_CAP_S = 20.0


@contextlib.contextmanager
def bounded(seconds: float = TIME_CAP_S, memory: int = MEMORY_CAP):
    """Fail on a hang (SIGALRM after ``seconds``) or a Python-heap peak above ``memory``."""
    def alarm(signum, frame):
        raise TimeoutError(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    tracemalloc.start()
    try:
        yield
        peak = tracemalloc.get_traced_memory()[1]
        assert peak < memory, f"peak {peak / 2**20:.0f} MiB above the {memory / 2**20:.0f} MiB cap"
    finally:
        tracemalloc.stop()
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# -- JPK header counts and declared sizes ----------------------------------------------------
N = 48


@pytest.fixture(scope="module")
def jpk_members(tmp_path_factory) -> list[tuple[str, bytes]]:
    z = np.linspace(0, 2e-6, N)
    ext = {"vDeflection": 1e-9 * z / 2e-6, "height": 50e-6 - z}
    ret = {k: v[::-1].copy() for k, v in ext.items()}
    wc = WriterCurve([WriterSegment("extend", 0.5, ext), WriterSegment("retract", 0.5, ret)],
                     spring_constant=0.1, sensitivity=5e-8)
    p = write_jpk_force(tmp_path_factory.mktemp("fz") / "v.jpk-force", wc)
    with zipfile.ZipFile(p) as zf:
        return [(i.filename, zf.read(i)) for i in zf.infolist()]


HOSTILE_NUMBERS = st.sampled_from(["0", "-1", "NaN", "Infinity", "-Infinity", "2.5", "1e14",
                                   "200000000", "2147483648", "np.float64(3.0)", "", "48",
                                   "47", "4294967295", "1E-300"])
COUNT_KEYS = ("force-segment-header.num-points", "channel.vDeflection.data.num-points",
              "channel.height.data.num-points", "channel.time.data.num-points",
              "channel.time.data.start", "channel.time.data.step",
              "force-segment-header.duration")


@settings(FAST, max_examples=40)
@given(data=st.data())
def test_jpk_counts_and_sizes(tmp_path, jpk_members, data):
    edits = data.draw(st.dictionaries(st.sampled_from(COUNT_KEYS), HOSTILE_NUMBERS, min_size=1,
                                      max_size=4), label="header edits")
    raster = data.draw(st.sampled_from([None, "0", "200000000", "2147483648", "NaN"]),
                       label="time channel num-points")
    if raster is not None:
        edits["channel.time.data.num-points"] = raster
    declared = data.draw(st.sampled_from([None, 0, 1, 10**6, 2**31, 2**32 - 1]),
                         label="declared size of vDeflection.dat")
    members = []
    for name, blob in jpk_members:
        if name.endswith("segment-header.properties"):
            lines = blob.decode("latin-1").splitlines()
            lines = [f"{ln.split('=')[0]}={edits[ln.split('=')[0]]}"
                     if ln.split("=")[0] in edits else ln for ln in lines]
            blob = ("\n".join(lines) + "\n").encode("latin-1")
        members.append((name, blob))
    p = tmp_path / "h.jpk-force"
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, blob in members:
            zf.writestr(name, blob)
    if declared is not None:
        raw = bytearray(p.read_bytes())
        target = b"segments/0/channels/vDeflection.dat"
        pos = raw.find(b"PK\x01\x02")
        while pos >= 0:
            n = struct.unpack_from("<H", raw, pos + 28)[0]
            if raw[pos + 46:pos + 46 + n] == target:
                struct.pack_into("<I", raw, pos + 24, declared)
            pos = raw.find(b"PK\x01\x02", pos + 4)
        p.write_bytes(bytes(raw))
    with bounded(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            for curve in afmconfocal.load(p):
                for seg in curve.segments:
                    t = seg.time
                    for c in seg.channel_names:
                        try:
                            v = seg.channel(c)
                        except LoaderError:
                            continue
                        assert len(t) in (0, len(v)) or c == "time"
        except LoaderError as exc:
            assert exc.path == str(p)


# -- confocal stacks --------------------------------------------------------------------------
@FAST
@given(data=st.data())
def test_stacks(tmp_path, data):
    h5py = pytest.importorskip("h5py")
    from afmconfocal.confocal.pipeline import analyse_record
    from afmconfocal.io import load_stack

    shape = (data.draw(st.integers(0, 3)), data.draw(st.integers(0, 40)),
             data.draw(st.integers(0, 40)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**16)))
    kind = data.draw(st.sampled_from(["noise", "constant", "nan", "inf", "sparse-nan"]))
    a = rng.random(shape).astype(np.float32) * 1000
    if kind == "constant":
        a[:] = 7
    elif kind == "nan":
        a[:] = np.nan
    elif kind == "inf":
        a[..., :3] = np.inf
    elif kind == "sparse-nan" and a.size:
        a.flat[rng.integers(0, a.size, 5)] = np.nan
    p = tmp_path / "s.h5"
    with h5py.File(p, "w") as f:
        f["frames"] = a
        f["frames"].attrs["pixel_size_x_m"] = data.draw(st.sampled_from([1e-7, -1.0, 0.0,
                                                                         np.nan, 1e-7]))
        f["frames"].attrs["pixel_size_z_m"] = 1e-7
    with bounded():
        try:
            st_ = load_stack(p)
        except LoaderError as exc:
            assert exc.path == str(p)
            return
        table = analyse_record(st_).table
        assert len(table) == st_.n_frames


# -- rheology tables -------------------------------------------------------------------------
HEADERS = ["omega_rad_s", "f_Hz", "omega_furlongs", "Gp_Pa", "Gp_kPa", "Gp_psi", "Gpp_Pa",
           "Gpp_MPa", "G'' [bar]", "t_s", "G_Pa", "x", ""]
CELLS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32).map(repr),
                  st.sampled_from(["nan", "inf", "-inf", "1e400", "x", "", "1,5", "5", "5"]))


@FAST
@given(data=st.data())
def test_rheology_tables(tmp_path, data):
    from afmconfocal.rheology import RheologyTableError, read_rheology

    ncol = data.draw(st.integers(1, 4))
    header = data.draw(st.lists(st.sampled_from(HEADERS), min_size=ncol, max_size=ncol))
    rows = data.draw(st.lists(st.lists(CELLS, min_size=ncol, max_size=ncol), max_size=12))
    delim = data.draw(st.sampled_from([",", "\t", ";", " "]))
    text = "\n".join([delim.join(header)] + [delim.join(r) for r in rows]) + "\n"
    p = tmp_path / "t.csv"
    p.write_text(text)
    with bounded():
        try:
            d = read_rheology(p)
        except RheologyTableError as exc:
            assert str(p) in str(exc)
            return
    x = getattr(d, "omega_rad_s", getattr(d, "t_s", None))
    assert np.all(np.isfinite(x)) and np.all(x > 0) and np.all(np.diff(x) >= 0)
    assert d.n < 2 or np.unique(x).size >= 2


# -- CLI number flags ------------------------------------------------------------------------
NUMBERS = st.one_of(st.none(), st.sampled_from(["nan", "inf", "-inf", "-1", "0", "8.5",
                                                  "8.5e-6", "1e-7", "1e300", "-0.0"]))


def _plausible(text: str | None, length: bool) -> bool:
    if text is None:
        return True
    v = float(text)
    return math.isfinite(v) and v > 0 and (not length or v <= 1e-3)


@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(radius=NUMBERS, px=NUMBERS, interval=NUMBERS)
def test_confocal_flags(tmp_path, capsys, radius, px, interval):
    args = ["confocal", str(SAMPLE / "confocal_folding.tif"), "--out", str(tmp_path / "o"),
            "--quiet", "--no-overlay"]
    for flag, v in (("--radius", radius), ("--pixel-size-x", px), ("--frame-interval", interval)):
        if v is not None:
            args.append(f"{flag}={v}")
    with bounded(60):
        rc = cli_main(args)
    err = capsys.readouterr().err
    ok = _plausible(radius, True) and _plausible(px, True) and _plausible(interval, False)
    assert rc == (0 if ok else 2), err
    assert "Traceback" not in err


@settings(max_examples=10, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(radius=NUMBERS, k=NUMBERS)
def test_batch_flags(tmp_path, capsys, radius, k):
    args = ["batch", str(SAMPLE / "adhesion_jkr_w5_e50k.jpk-force"), "--out",
            str(tmp_path / "b"), "--quiet", "--no-plots", "--jobs", "1"]
    if radius is not None:
        args.append(f"--radius={radius}")
    if k is not None:
        args.append(f"--spring-constant={k}")
    with bounded(60):
        rc = cli_main(args)
    err = capsys.readouterr().err
    ok = _plausible(radius, True) and _plausible(k, False)
    assert (rc == 2) == (not ok), (rc, err)
    assert rc in (0, 1, 2) and "Traceback" not in err
