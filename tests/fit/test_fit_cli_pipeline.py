"""``afmconfocal fit-interface``, the pipelines' ``[fit_interface]`` table (validation and
the report section), and the section opened in headless Chromium (stand-in simulator)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from afmconfocal.cli import main
from afmconfocal.fit import RESULT_SCHEMA, fit_config
from afmconfocal.fit.standin import standin_measurements
from afmconfocal.workflow.pipeline import load_pipeline
from fem.problem.spec import SceneError

CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                 if shutil.which(n)), None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
NO_CHROMIUM = "Chromium not installed (Debian: apt-get install chromium)"


def images_decoded(page: Path, tmp_path: Path) -> tuple[int, int, int]:
    """(decoded, on the page per the browser, <img> tags in the file)."""
    common = [CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([*common, "--virtual-time-budget=5000", "--dump-dom",
                          page.resolve().as_uri()], capture_output=True, text=True,
                         timeout=120).stdout
    m = re.search(r'data-images="(\d+)/(\d+)"', dom)
    assert m, "the page's load check did not run"
    return int(m.group(1)), int(m.group(2)), page.read_text().count("<img ")


def test_cli_fits_a_measurements_file(tmp_path, capsys):
    meas = standin_measurements(5.5e3, 1.4e-6, seed=7)
    mj = meas.save(tmp_path / "measurements.json")
    out = tmp_path / "fit"
    assert main(["fit-interface", str(mj), "--out", str(out), "--simulator", "standin",
                 "--budget", "24", "--sigma-max", "1e3", "2e4"]) == 0
    text = capsys.readouterr().out
    assert "best σ_max" in text and "24 simulations (24 run now)" in text
    d = json.loads((out / "fit_interface.json").read_text())
    assert d["schema"] == RESULT_SCHEMA
    assert d["simulations"] == 24 and len(d["evaluations"]) == 12
    assert abs(d["best"]["sigma_max_Pa"] / 5.5e3 - 1) < 0.1
    assert set(d["identified"]) == {"sigma_max", "delta_f", "W_ad"}
    lo, hi = d["region"]["sigma_max_Pa"]
    assert lo < d["best"]["sigma_max_Pa"] < hi
    assert np.shape(d["grid"]["misfit"]) == (121, 121)
    for name in ("misfit_map.png", "best_fit.png", "fit_interface.html", "fit_state.json",
                 "measurements.json"):
        assert (out / name).is_file(), name
    # again: everything from the store
    assert main(["fit-interface", str(mj), "--out", str(out), "--simulator", "standin",
                 "--budget", "24", "--sigma-max", "1e3", "2e4"]) == 0
    assert "24 simulations (0 run now)" in capsys.readouterr().out
    if CHROMIUM:
        ok, total, tags = images_decoded(out / "fit_interface.html", tmp_path)
        assert ok == total == tags == 2


def test_cli_bad_input(tmp_path, capsys):
    (tmp_path / "m.json").write_text('{"schema": "afmconfocal.fit-measurements/1", '
                                     '"lateral": []}')
    assert main(["fit-interface", str(tmp_path / "m.json"), "--out", str(tmp_path / "o"),
                 "--simulator", "standin"]) == 2
    assert "no lateral tests" in capsys.readouterr().err
    assert main(["fit-interface", str(tmp_path / "nothing"), "--out", str(tmp_path / "o2"),
                 "--simulator", "standin"]) == 2
    assert "no such file or folder" in capsys.readouterr().err


@pytest.mark.parametrize("table, key, words", [
    ("budjet = 3", "budjet", "did you mean 'budget'"),
    ("sigma_max = [5e3, 1e3]", "sigma_max", "increasing"),
    ("confidence = 1.5", "confidence", "< 1"),
    ('simulator = "femm"', "simulator", "did you mean 'fem'"),
    ("weights = { curv = 1.0 }", "curv", "did you mean 'curve'"),
    ("scene = { solver = { rtoll = 1e-4 } }", "rtoll", "rtol"),
])
def test_bad_fit_interface_keys_name_the_table_and_key(tmp_path, table, key, words):
    p = tmp_path / "p.toml"
    p.write_text(f"[pipeline]\nname = 'x'\n\n[fit_interface]\n{table}\n")
    with pytest.raises(SceneError) as err:
        load_pipeline(p)
    msg = str(err.value)
    assert str(p) in msg and "fit_interface" in msg and key in msg, msg
    assert words in msg, msg


def test_fit_config_from_a_table():
    cfg = fit_config({"budget": 12, "sigma_max": [2e3, 9e3], "weights": {"fold": 0.5},
                      "scene": {"solver": {"rtol": 1e-4}}}, level="standard")
    assert cfg.budget == 12 and cfg.sigma_max == (2e3, 9e3) and cfg.level == "standard"
    assert cfg.weights == {"curve": 1.0, "peak": 1.0, "x_peak": 1.0, "fold": 0.5, "W_ad": 1.0}
    assert cfg.scene == {"solver": {"rtol": 1e-4}}


PIPELINE = """
[pipeline]
name = "fit"
data = "lab"
level = "fast"

[fit_interface]
simulator = "standin"
budget = 16
sigma_max = [1e3, 20e3]

[report]
title = "interface fit"
"""


def test_pipeline_fits_the_interface_into_the_report(tmp_path):
    from afmconfocal.synth.lateral_files import generate_set

    generate_set(tmp_path / "lab", seed=3, speeds=(1e-6,), ratios=(0.4,), points=1200)
    (tmp_path / "lab" / "probe.json").write_text('{"radius_m": 8.5e-6}')
    p = tmp_path / "fit.toml"
    p.write_text(PIPELINE)
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "--quiet"]) == 0
    d = json.loads((out / "fit_interface" / "fit_interface.json").read_text())
    assert d["schema"] == RESULT_SCHEMA and d["simulations"] <= 16
    assert len(d["tests"]) == 2  # the fold and the no-fold test of the set
    page = out / "report" / "index.html"
    html = page.read_text()
    assert "Interface fit: σ_max and δ_f" in html
    assert (out / "store" / ".standin-log").is_file()  # the pipeline's store
    if CHROMIUM:
        ok, total, tags = images_decoded(page, tmp_path)
        assert ok == total == tags >= 2


def test_cli_fits_a_pipeline_with_overrides(tmp_path, capsys):
    from afmconfocal.synth.lateral_files import generate_set

    generate_set(tmp_path / "lab", seed=4, speeds=(1e-6,), ratios=(0.4,), points=1200)
    (tmp_path / "lab" / "probe.json").write_text('{"radius_m": 8.5e-6}')
    p = tmp_path / "fit.toml"
    p.write_text(PIPELINE)
    out = tmp_path / "fit"
    assert main(["fit-interface", str(p), "--out", str(out), "--budget", "10"]) == 0
    assert "10 simulations (10 run now)" in capsys.readouterr().out
    d = json.loads((out / "fit_interface.json").read_text())
    assert d["config"]["budget"] == 10 and d["config"]["simulator"] == "standin"
    assert d["config"]["level"] == "fast" and d["config"]["sigma_max"] == [1e3, 20e3]
    assert (out / "batch" / "curves.csv").is_file()


def test_model_error_defaults_by_level():
    from afmconfocal.fit import FitConfig
    from afmconfocal.simulate.levels import level

    assert FitConfig().model_error == 0.06  # fast: the 1 um mesh's F_peak scatter
    # other levels: their measured F_peak spread over mesh shifts (levels.json), >= 0.03
    for name in ("folds", "standard", "fine"):
        spread = level(name).spread["F_peak"]
        assert FitConfig(level=name).model_error == pytest.approx(max(spread, 0.03))
    assert 0.04 < FitConfig(level="fine").model_error < 0.06
    assert FitConfig(level="fast", model_error=0.02).model_error == 0.02
    assert fit_config({"model_error": 0.1}).model_error == 0.1
