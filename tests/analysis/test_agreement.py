"""The measured-against-simulated table: numbers, the peak-not-reached mark, the fold outcome
measured by the matched stack."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from afmconfocal.workflow.accuracy import falls_after_maximum
from afmconfocal.workflow.agreement import (
    agreement_table,
    match_key,
    measured_fold,
    stack_for,
)
from afmconfocal.workflow.report import (
    ReportData,
    SimulatedCurve,
    _reached,
    _sim_table,
    write_report,
)

X = np.linspace(0, 10e-6, 2001)


def _curve(F_peak: float, x_peak: float, x: np.ndarray = X) -> np.ndarray:
    """A rise to F_peak at x_peak, then a fall to 60 %."""
    return np.where(x <= x_peak, F_peak * np.sin(0.5 * np.pi * x / x_peak),
                    0.6 * F_peak)


def _lateral(F_peak=500e-9, x_peak=5e-6, flags=()):
    f = _curve(F_peak, x_peak)
    i = int(np.argmax(f))
    return SimpleNamespace(x_m=X, force_N=f, F_peak_N=float(f[i]), x_peak_m=float(X[i]),
                           speed_m_per_s=1e-6, flags=flags)


def _sim(F_peak, x_peak, name="a_lateral.jpk-force", *, end=10e-6, fold=False,
         fold_size=0.0):
    x = np.linspace(0.005e-6, end, 400)
    f = _curve(F_peak, x_peak, x)
    i = int(np.argmax(f))
    return SimulatedCurve(label="scene", meta={}, x_m=x, force_N=f, measured=name,
                          summary={"F_peak_N": float(f[i]), "x_peak_m": float(x[i]),
                                   "fold_before_peak": fold, "fold_size_at_peak_m": fold_size})


def test_peak_reached_needs_a_fall_after_the_maximum():
    assert falls_after_maximum(_curve(1.0, 5e-6))
    assert not falls_after_maximum(np.sqrt(X))  # still rising at the end of the slide
    assert not falls_after_maximum(np.minimum(X, 9e-6) * (1 - 0.05 * (X > 9.5e-6)))  # 5 % dip


def test_numbers_of_a_matching_scene():
    lat = {("/lab/a_lateral.jpk-force", 0): _lateral()}
    df = agreement_table(lat, [_sim(510e-9, 5.1e-6)], data="/lab")
    row = df.iloc[0]
    assert row.file == "a_lateral.jpk-force" and row.status == "peak reached"
    assert row["F_peak measured (nN)"] == pytest.approx(500, rel=1e-6)
    assert row["F_peak error (%)"] == pytest.approx(2.0, abs=0.02)
    assert row["x_peak difference (µm)"] == pytest.approx(0.1, abs=0.03)
    # up to the measured peak the simulated curve is 2 % higher and 2 % stretched in x
    assert 0.5 < row["RMS ΔF_L to the peak (% of F_peak)"] < 3.0
    assert bool(row.agrees)
    off = agreement_table(lat, [_sim(540e-9, 5.0e-6)], data="/lab").iloc[0]
    assert off["F_peak error (%)"] == pytest.approx(8.0, abs=0.05) and not off.agrees


def test_a_scene_that_did_not_peak_is_marked_and_gives_no_F_peak(tmp_path):
    lat = {("/lab/a_lateral.jpk-force", 0): _lateral()}
    short = _sim(500e-9, 5e-6, end=3e-6)  # the slide ends before the peak
    row = agreement_table(lat, [short]).iloc[0]
    assert row.status == "peak not reached (simulated)"
    assert pd.isna(row["F_peak simulated (nN)"]) and pd.isna(row["F_peak error (%)"])
    assert pd.isna(row["x_peak simulated (µm)"]) and row.agrees is None
    tab = _sim_table(ReportData(simulated=[short]))
    assert pd.isna(tab["F_peak (nN)"].iloc[0]) and not tab["peak reached"].iloc[0]
    page = write_report(ReportData(title="t", simulated=[short]), tmp_path).read_text()
    # drawn, if at all, as a lower bound (the F_peak figure's "no peak" markers), never as a peak
    assert not _reached(short)
    assert "Simulated scenes" in page
    flagged = agreement_table({("/lab/a_lateral.jpk-force", 0): _lateral(
        flags=("ends_before_peak",))}, [_sim(500e-9, 5e-6)]).iloc[0]
    assert flagged.status == "peak not reached (measured)" and flagged.agrees is None


def test_stack_matching_by_name():
    assert match_key("d/strong_dR0.4_confocal.tif") == match_key(
        "d/strong_dR0.4_lateral.jpk-force") == ("d", "strong_dR0.4")
    stacks = ["d/strong_dR0.2_confocal.tif", "d/strong_dR0.4_confocal.tif",
              "e/strong_dR0.4_confocal.tif", "d/x.ome.tif"]
    assert stack_for("d/strong_dR0.4_lateral.jpk-force", stacks) == stacks[1]
    assert stack_for("d/x_lateral.jpk-force", stacks) == stacks[3]
    assert stack_for("d/other_lateral.jpk-force", stacks) is None


def test_measured_fold_uses_the_frames_up_to_the_peak():
    frames = pd.DataFrame({"t_s": 3.0 + np.arange(10.0),  # 1 µm per frame at 1 µm/s
                           "fold_detected": [False] * 6 + [True] * 4,
                           "fold_size_m": [0.0] * 6 + [1e-6, 1.5e-6, 2e-6, 2.5e-6]})
    assert measured_fold(frames, 1e-6, 7.5e-6) == (True, 1.5e-6, 8)
    assert measured_fold(frames, 1e-6, 5.5e-6) == (False, 0.0, 6)
    assert measured_fold(frames, 2e-6, 7.5e-6) == (False, 0.0, 4)  # faster: frame 6 at 12 µm
    lat = {("/lab/a_lateral.jpk-force", 0): _lateral(x_peak=7.5e-6)}
    row = agreement_table(lat, [_sim(500e-9, 7.5e-6, fold=True, fold_size=1.4e-6)],
                          {"/lab/a_confocal.tif": frames}).iloc[0]
    assert row.stack == "a_confocal.tif" and row["frames to the peak"] == 8
    assert bool(row["fold measured"]) and bool(row["fold outcome agrees"])
    assert row["fold size measured (µm)"] == pytest.approx(1.5)
    assert row["fold size simulated (µm)"] == pytest.approx(1.4)
    miss = agreement_table(lat, [_sim(500e-9, 7.5e-6, fold=False)],
                           {"/lab/a_confocal.tif": frames}).iloc[0]
    assert not miss["fold outcome agrees"] and not miss.agrees


def test_interface_per_file_glob(tmp_path):
    """``[[simulate.interface]]``: the first glob matching a file's name (relative to the
    data folder) gives its interface; other files take ``[simulate]``'s; a misspelt or
    missing key is an error naming the table and the key."""
    from afmconfocal.workflow.pipeline import interface_for, load_pipeline

    (tmp_path / "lab" / "day2").mkdir(parents=True)
    head = '[pipeline]\ndata = "lab"\n[simulate]\nsigma_max = 2.5e3\ndelta_f = 2e-6\n'
    p = tmp_path / "p.toml"
    p.write_text(head + '[[simulate.interface]]\nfiles = "day2/strong_*"\nsigma_max = 8e3\n'
                 '[[simulate.interface]]\nfiles = "*strong*"\nW_ad = 1e-3\n')
    pl = load_pipeline(p)
    lab = tmp_path / "lab"
    spec, glob = interface_for(lab / "day2" / "strong_a.jpk-force", pl.simulate, pl.data)
    assert glob == "day2/strong_*" and spec["sigma_max"] == 8e3 and spec["delta_f"] == 2e-6
    spec, glob = interface_for(lab / "strong_b.jpk-force", pl.simulate, pl.data)
    assert glob == "*strong*" and spec["W_ad"] == 1e-3 and "sigma_max" not in spec
    spec, glob = interface_for(lab / "weak.jpk-force", pl.simulate, pl.data)
    assert glob == "" and spec["sigma_max"] == 2.5e3 and "interface" not in spec
    for body, key in (('files = "a*"\nsigma_maxx = 8e3\n', "sigma_maxx"),
                      ('sigma_max = 8e3\n', "files"), ('files = "a*"\n', "sigma_max")):
        p.write_text(head + "[[simulate.interface]]\n" + body)
        with pytest.raises(ValueError, match=rf"\[simulate.interface 1\] {key}"):
            load_pipeline(p)
