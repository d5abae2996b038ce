"""The report's indentation section: the modulus map and E against 3·G of the rheology."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from afmconfocal.indentation.compare import compare_with_prony
from afmconfocal.workflow.batch import run_batch
from afmconfocal.workflow.pipeline import _indentation_section
from afmconfocal.workflow.report import ReportData, write_report

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"
PRONY = SAMPLE / "rheology_sylgard60.truth.json"  # the true Prony series (fit.json schema)


def test_compare_with_prony_numbers():
    prony = json.loads(PRONY.read_text())
    c = compare_with_prony(10e3, prony, contact_time_s=0.42)
    assert c.E_from_G_inf_Pa == pytest.approx(3 * 1890.0)
    assert c.difference_G_inf == pytest.approx(10e3 / 5670 - 1)
    g = 1890 + sum(m["G_Pa"] * pytest.importorskip("numpy").exp(-0.42 / m["tau_s"])
                   for m in prony["modes"])
    assert c.E_from_G_t_Pa == pytest.approx(3 * g)
    assert "+76%" in c.sentence() and "kPa" in c.sentence()


def test_report_shows_the_map_and_the_comparison(tmp_path):
    folder = tmp_path / "data"
    folder.mkdir()
    shutil.copy(SAMPLE / "map_4x4_tilted.jpk-force-map", folder)
    shutil.copy(SAMPLE / "probe.json", folder)
    run_batch(folder, tmp_path / "out" / "batch", progress=False)
    table = pd.read_csv(tmp_path / "out" / "batch" / "curves.csv")
    data = ReportData(title="t", batch=table)
    _indentation_section(data, table, tmp_path / "out" / "batch", PRONY)
    assert [p.name for p in data.modulus_maps] == ["map_4x4_tilted.jpk-force-map.modulus.png"]
    row = data.modulus_comparison.iloc[0]
    assert row["E median (kPa)"] == pytest.approx(10.0, rel=0.01)
    assert row["3 G∞ (kPa)"] == pytest.approx(5.67)
    assert row["E / 3 G∞ − 1 (%)"] == pytest.approx(100 * (10 / 5.67 - 1), abs=1.5)
    # the map's approach lasts 0.42 s in contact; G(t_c) of the Prony series is 3.3 kPa
    assert row["t_c (s)"] == pytest.approx(0.42, abs=0.02)
    assert abs(row["E / 3 G(t_c) − 1 (%)"]) < 5
    page = write_report(data, tmp_path / "report").read_text()
    assert "<h2>Indentation modulus</h2>" in page
    assert "Young&#x27;s modulus (kPa) and contact-point height" in page
    assert "3·G∞ = 5.67 kPa" in page and "E / 3 G∞ − 1 (%)" in page
