"""The virtual lab: files read back by the project's loaders and by afmformats / tifffile,
and fem's numbers recovered through the project's own analysis with no truth passed in."""

from __future__ import annotations

import copy
import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import afmconfocal
from afmconfocal.lateral.analysis import lateral_segment
from afmconfocal.virtual import LEVER, ResultError, line_to_total, load_result

REPO = Path(__file__).resolve().parents[2]


def truth(path: Path) -> dict:
    return json.loads(path.with_name(path.name + ".truth.json").read_text())


def test_virtual_lab_writes_every_instrument(virtual_lab, fem_results):
    manifest = json.loads((virtual_lab / "virtual.json").read_text())
    assert manifest["schema"] == "afmconfocal.virtual-lab/1"
    assert [e["result"] for e in manifest["results"]] == list(fem_results)
    for name in fem_results:
        for f in (f"{name}_lateral.jpk-force", f"{name}_normal.jpk-force",
                  f"{name}_confocal.tif", f"{name}_confocal.frames.csv",
                  f"{name}_rheometer.tsv"):
            assert (virtual_lab / f).is_file(), f
    # α lives only in the truth files, not in anything the analysis reads
    assert truth(virtual_lab / "calibration_glass.jpk-force")["alpha_N_per_V"] == \
        LEVER.lateral_factor_N_per_V
    raw = (virtual_lab / f"{next(iter(fem_results))}_lateral.jpk-force").read_bytes()
    assert b"alpha" not in raw and b"lateral_factor" not in raw


def test_virtual_force_is_line_force_times_diameter(fem_results):
    r = load_result(fem_results["weak_dR0.4"])
    h = r.history
    np.testing.assert_allclose(line_to_total(h["F_lateral_line_N_per_m"], r.radius_m),
                               h["F_lateral_N"], rtol=1e-6, atol=1e-15)
    fl, fn = r.force_at(h["time_s"].to_numpy())
    np.testing.assert_allclose(fl, h["F_lateral_N"], rtol=1e-6, atol=1e-15)
    np.testing.assert_allclose(fn, h["F_normal_N"], rtol=1e-6, atol=1e-15)


def test_virtual_jpk_files_read_back_by_afmformats(virtual_lab, fem_results):
    """afmformats reads the two-segment normal curve whole; the lateral test and the
    friction loops (4 and 14 segments, which its imaging-mode check refuses) are decoded
    segment by segment with its own ``.dat`` reader and the file's conversion slots."""
    afmformats = pytest.importorskip("afmformats", reason="afmformats (test extra) not installed")
    from afmformats.formats.fmt_jpk import jpk_data
    from afmformats.formats.fmt_jpk.jpk_reader import ArchiveCache, JPKReader

    name = next(iter(fem_results))
    p = virtual_lab / f"{name}_normal.jpk-force"
    ours = afmconfocal.load(p)[0]
    theirs = afmformats.load_data(p)[0]
    np.testing.assert_array_equal(theirs["force"], np.concatenate(
        [s.channels["vDeflection"] for s in ours.segments]))
    np.testing.assert_array_equal(theirs["height (measured)"], np.concatenate(
        [s.channels["measuredHeight"] for s in ours.segments]))
    assert theirs.metadata["spring constant"] == LEVER.spring_constant_N_per_m
    assert theirs.metadata["sensitivity"] == LEVER.sensitivity_m_per_V
    for fname in (f"{name}_lateral.jpk-force", "calibration_glass.jpk-force"):
        p = virtual_lab / fname
        ours = afmconfocal.load(p)[0]
        reader = JPKReader(p)
        arc = ArchiveCache.get(p)
        for i, seg in enumerate(ours.segments):
            prop = reader._get_index_segment_properties(0, i)
            with arc.open(f"segments/{i}/channels/vDeflection.dat") as fd:
                force, unit, _ = jpk_data.load_dat_unit(fd, name="vDeflection",
                                                        properties=prop, slot="force")
            assert unit == "N"
            np.testing.assert_allclose(force, seg.channels["vDeflection"], rtol=1e-12,
                                       atol=1e-18)


def test_virtual_stack_reads_back_with_tifffile_and_load_stack(virtual_lab, fem_results):
    tifffile = pytest.importorskip("tifffile")
    from afmconfocal.io import load_stack

    name = next(iter(fem_results))
    p = virtual_lab / f"{name}_confocal.tif"
    frames = pd.read_csv(virtual_lab / f"{name}_confocal.frames.csv")
    t = truth(p)
    with tifffile.TiffFile(p) as tf:
        assert tf.is_imagej
        arr = tf.asarray()
        assert arr.dtype == np.uint16 and arr.shape == (len(frames), 128, 256)
        assert tf.imagej_metadata["finterval"] == pytest.approx(t["frame_interval_s"])
    st = load_stack(p)
    assert st.pixel_size_x_m == pytest.approx(0.2e-6, rel=1e-6)
    assert st.pixel_size_z_m == pytest.approx(0.2e-6, rel=1e-6)
    # frame times are the stage clock's, less the first frame's time
    np.testing.assert_allclose(st.frame_times_s + frames["t_s"].iloc[0], frames["t_s"],
                               atol=1e-9)
    # and the stage had moved by then what the lateral file's stage channel says
    lat = afmconfocal.load(virtual_lab / f"{name}_lateral.jpk-force")[0]
    seg = lateral_segment(lat)
    t_lat = seg.time + truth(virtual_lab / f"{name}_lateral.jpk-force")["segments"][
        "lateral"]["t_file_start_s"]
    moving = frames["t_s"].between(t_lat[0], t_lat[-1])
    x_at = np.interp(frames["t_s"][moving], t_lat, seg.channels["stageX"])
    np.testing.assert_allclose(x_at, frames["stage_x_m"][moving], atol=0.02e-6)


def test_virtual_recovery_through_the_batch(virtual_lab, fem_results, tmp_path):
    """α, F_peak, x_peak, d/R and W_ad from ``afmconfocal batch`` on the virtual files,
    against fem's summary and the scene (nothing passed to the analysis but the folder)."""
    from afmconfocal.workflow.batch import run_batch

    s = run_batch(virtual_lab, tmp_path / "out", plots=False, progress=False, jobs=1)
    assert not s.failed, s.failed
    cal = json.loads((tmp_path / "out" / "calibration.json").read_text())
    assert cal["alpha_N_per_V"] == pytest.approx(LEVER.lateral_factor_N_per_V, rel=0.02)
    rows = pd.read_csv(s.table)
    for name, path in fem_results.items():
        r = load_result(path)
        sm = r.summary
        lat = rows[rows.file.str.endswith(f"{name}_lateral.jpk-force")].iloc[0]
        assert r.peak_reached
        assert lat.F_peak_N == pytest.approx(sm["F_peak_N"], rel=0.03)
        assert abs(lat.x_peak_m - sm["x_peak_m"]) < 0.3e-6
        assert abs(lat.d_over_R - r.scene["loading"]["depth"] / r.radius_m) < 0.01
        nor = rows[rows.file.str.endswith(f"{name}_normal.jpk-force")].iloc[0]
        itf = r.scene["interface"]
        assert nor.W_ad_J_m2 == pytest.approx(0.5 * itf["sigma_max"] * itf["delta_f"], rel=0.05)


@pytest.mark.parametrize("prony", [False, True])
def test_virtual_rheometer_gives_back_G_inf(fem_results, tmp_path, prony):
    from afmconfocal.rheology import fit_prony, read_rheology
    from afmconfocal.virtual.rheometer import sweep_table

    r = load_result(fem_results["weak_dR0.4"])
    if prony:  # the paper's 60:1 Sylgard series as the substrate
        sc = copy.deepcopy(r.scene)
        sc["material"]["prony"] = str(REPO / "fem" / "scenes" / "paper_prony.json")
        r = dataclasses.replace(r, scene=sc)
    text, t = sweep_table(r, np.random.default_rng(0))
    (tmp_path / "sweep.tsv").write_text(text)
    fit = fit_prony(read_rheology(tmp_path / "sweep.tsv"))
    assert fit.series.G_inf_Pa == pytest.approx(t["G_inf_Pa"], rel=0.02)
    assert t["G_inf_Pa"] == pytest.approx(r.shear_modulus_Pa)


def test_virtual_lab_is_deterministic(fem_results, tmp_path):
    from afmconfocal.virtual import write_virtual_lab

    path = fem_results["weak_dR0.2"]
    a = write_virtual_lab([path], tmp_path / "a", seed=3, instruments=("lateral",))
    b = write_virtual_lab([path], tmp_path / "b", seed=3, instruments=("lateral",))
    assert [p.name for p in a] == [p.name for p in b]
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes(), pa.name


def test_virtual_bad_result_folder_is_named(fem_results, tmp_path):
    from afmconfocal.cli import main

    bad = tmp_path / "bad"
    shutil.copytree(fem_results["weak_dR0.2"], bad)
    (bad / "history.csv").unlink()
    with pytest.raises(ResultError, match=r"bad: no history\.csv"):
        load_result(bad)
    (bad / "history.csv").write_text("time_s,x_m\n0,0\n1,0\n")
    with pytest.raises(ResultError, match=r"history\.csv: missing columns z_m"):
        load_result(bad)
    shutil.copy(fem_results["weak_dR0.2"] / "history.csv", bad / "history.csv")
    (bad / "scene.json").unlink()
    with pytest.raises(ResultError, match="no scene.json"):
        load_result(bad)
    assert main(["virtual", str(bad), "--out", str(tmp_path / "o")]) == 2


def test_virtual_cli_writes_the_files(fem_results, tmp_path, capsys):
    from afmconfocal.cli import main
    from afmconfocal.cli.virtual import INSTRUMENTS
    from afmconfocal.virtual import INSTRUMENTS as LAB_INSTRUMENTS

    assert INSTRUMENTS == LAB_INSTRUMENTS

    out = tmp_path / "lab"
    assert main(["virtual", str(fem_results["weak_dR0.2"]), "--out", str(out),
                 "--only", "lateral", "--only", "rheometer"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"weak_dR0.2_lateral.jpk-force", "weak_dR0.2_rheometer.tsv",
            "calibration_glass.jpk-force", "probe.json", "virtual.json"} <= names
    assert not any("confocal" in n or "normal" in n for n in names)
    assert "weak_dR0.2_lateral.jpk-force" in capsys.readouterr().out


def test_virtual_trimmed_result_records_the_same_experiment(fem_results, tmp_path):
    """A trimmed copy (float32 displacements of every other snapshot) gives the same
    lateral test bytes and the same per-frame truth at the frames it keeps."""
    from afmconfocal.virtual.confocal import render_stack
    from afmconfocal.virtual.lateral import lateral_test
    from afmconfocal.virtual.result import write_trimmed_result

    full = load_result(fem_results["weak_dR0.2"])
    small = load_result(write_trimmed_result(full, tmp_path / "small", every=2))
    assert (tmp_path / "small" / "result.h5").stat().st_size < 0.5 * (
        full.path / "result.h5").stat().st_size
    a = lateral_test(full, np.random.default_rng(1))[1]
    b = lateral_test(small, np.random.default_rng(1))[1]
    assert a["F_peak_N"] == b["F_peak_N"] and a["segments"] == b["segments"]
    _, rows_full, dt_full = render_stack(full, np.random.default_rng(0))
    _, rows_small, dt_small = render_stack(small, np.random.default_rng(0))
    assert dt_small == pytest.approx(2 * dt_full)
    kept = pd.DataFrame(rows_full).iloc[::2].reset_index(drop=True)
    got = pd.DataFrame(rows_small)
    n = min(len(kept), len(got))
    assert n >= len(kept) - 1
    for col in ("fem_time_s", "depth_m", "fold_size_m", "center_x_m"):
        np.testing.assert_allclose(got[col][:n], kept[col][:n], atol=1e-12)
    np.testing.assert_allclose(got["depth_edges_m"][:n], kept["depth_edges_m"][:n], atol=1e-9)
