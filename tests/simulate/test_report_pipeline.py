"""Pipelines end to end, and the HTML report opened in headless Chromium."""

from __future__ import annotations

import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from afmconfocal.cli import main
from afmconfocal.synth.lateral_files import generate
from afmconfocal.workflow.pipeline import load_pipeline

CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                 if shutil.which(n)), None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]

PIPELINE = """
[pipeline]
name = "tiny"
data = "lab"
level = "fast"
jobs = 1

[simulate]
from = "lateral"
max_scenes = 2
slide_distance = 2e-6

[[sweep]]
name = "depths"
d_over_R = [0.2, 0.3]
v = [1e-6]
slide_distance = 2e-6

[report]
title = "tiny pipeline"
"""


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    root = tmp_path_factory.mktemp("pipe")
    generate(root / "lab", seed=2)
    p = root / "tiny.toml"
    p.write_text(PIPELINE)
    return p


def test_pipeline_runs_and_reuses(pipeline, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(pipeline), "--out", str(out), "--quiet"]) == 0
    first = capsys.readouterr().out
    assert re.search(r"scenes: 4 simulated, 0 reused, 0 failed", first), first
    t0 = time.perf_counter()
    assert main(["run", str(pipeline), "--out", str(out), "--quiet"]) == 0
    second = capsys.readouterr().out
    assert re.search(r"scenes: 0 simulated, 4 reused", second), second
    assert time.perf_counter() - t0 < 30
    assert (out / "report" / "index.html").is_file()


def test_bad_pipeline_file(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text('[pipeline]\ndata = "nowhere"\n')
    with pytest.raises(ValueError, match="does not exist"):
        load_pipeline(p)
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium not installed (Debian: apt-get install "
                    "chromium; .ci/run installs it)")
def test_report_in_headless_chromium(pipeline, tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(pipeline), "--out", str(out), "--quiet"]) == 0
    page = (out / "report" / "index.html").resolve()
    n_img = page.read_text().count("<img ")
    assert n_img >= 2  # measured vs simulated F_L, F_peak against d/R and v
    common = [CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([*common, "--virtual-time-budget=5000", "--dump-dom", page.as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    m = re.search(r'data-images="(\d+)/(\d+)"', dom)
    assert m, "the page's load check did not run"
    assert m.group(1) == m.group(2) == str(n_img), f"images decoded: {m.group(0)}"
    # the agreement table as the browser built it holds the numbers of agreement.csv
    import pandas as pd

    rows = _read_table(dom, "agreement")
    want = pd.read_csv(out / "agreement.csv", keep_default_na=False)
    assert rows[0] == list(want.columns) and len(rows) == 1 + len(want) == 3
    cells = [dict(zip(rows[0], r, strict=True)) for r in rows[1:]]
    assert [c["file"] for c in cells] == list(want.file)
    for c, (_, w) in zip(cells, want.iterrows(), strict=True):
        assert c["status"] == w["status"]
        for col in ("F_peak measured (nN)", "F_peak simulated (nN)", "x_peak difference (µm)",
                    "RMS ΔF_L to the peak (nN)"):
            if w[col] == "":
                assert c[col] == "", col
            else:
                assert float(c[col]) == pytest.approx(float(w[col]), rel=1e-3, abs=1e-9), col
    shot = tmp_path / "report.png"
    subprocess.run([*common, "--window-size=1200,1400", f"--screenshot={shot}", page.as_uri()],
                   capture_output=True, timeout=120)
    print(f"report screenshot: {shot}")
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert img.std() > 10, "the page is blank"


def _read_table(dom: str, table_id: str) -> list[list[str]]:
    """Header and body rows (cell texts) of the page's table ``id=table_id``."""
    m = re.search(rf'<table[^>]*id="{table_id}"[^>]*>(.*?)</table>', dom, re.S)
    assert m, f"no table id={table_id} in the page"
    return [[re.sub(r"<[^>]+>", "", c).strip()
             for c in re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", tr, re.S)]
            for tr in re.findall(r"<tr[^>]*>(.*?)</tr>", m.group(1), re.S)]


def test_paper_fig5_pipeline_expands_to_the_fem_physics_points():
    """``pipelines/paper_fig5.toml`` names every fold / no-fold point of the fem physics
    acceptance, each scene with the paper scenes' solver, damping and stop settings
    merged in from its ``[scene]`` table and the paper's Prony series where viscoelastic."""
    from afmconfocal.simulate.foldmap import _scene
    from afmconfocal.workflow.pipeline import expand_sweep

    pl = load_pipeline(Path(__file__).parents[2] / "pipelines" / "paper_fig5.toml")
    assert pl.prony is not None and pl.prony.name == "paper_prony.json"
    scenes = [sc for sw in pl.sweeps
              for sc in expand_sweep(sw, prony=pl.prony, level=pl.level, scene=pl.scene)]
    points = {(sc["interface"]["sigma_max"], round(sc["interface"]["delta_f"] * 1e9),
               "prony" in sc["material"], sc["meta"]["d_over_R"], sc["meta"]["v_m_per_s"])
              for sc in scenes}
    for sigma, delta_f_nm, visco, dR, v in [
            (2.5e3, 2000, False, 0.4, 1e-6), (5.5e3, 2000, False, 0.4, 1e-6),
            (8e3, 2000, False, 0.4, 1e-6), (3e3, 667, False, 0.4, 1e-6),
            (3e3, 10000, False, 0.4, 1e-6), (20e3, 2000, True, 0.4, 1e-6),
            (4e3, 2000, True, 0.4, 1e-6), (4e3, 2000, True, 0.4, 10e-6),
            (4e3, 2000, True, 0.2, 1e-6)]:
        assert (sigma, delta_f_nm, visco, dR, v) in points
    for sc in scenes:
        assert sc["mesh"]["surface_element"] == pytest.approx(0.4e-6)
        assert sc["solver"]["rtol"] == 1e-4 and sc["solver"]["min_increment"] == 1e-7
        assert sc["damping"] == {"factor": 0.01, "max_scale": 64}
        assert sc["loading"]["stop"] == "peak" and sc["loading"]["depth"] > 0
    fm = _scene(8e-3, 4e3, {"level": pl.level, "scene": pl.scene})
    assert fm["solver"]["rtol"] == 1e-4 and fm["interface"]["delta_f"] == pytest.approx(4e-6)
    with pytest.raises(ValueError, match="must be a table"):
        expand_sweep(pl.sweeps[0], prony=None, level="fast", scene={"solver": 1})


def test_sweep_mesh_shift_gives_one_scene_per_shift():
    """``mesh_shift`` is a sweep axis: each value moves that scene's mesh (``[mesh]
    shift``) and is kept in the scene's meta for the convergence table."""
    from afmconfocal.workflow.pipeline import expand_sweep

    sweep = {"name": "shifts", "sigma_max": [5.5e3], "surface_element": [0.4e-6],
             "mesh_shift": [0.0, 0.05e-6, 0.1e-6]}
    scenes = expand_sweep(sweep, prony=None, level="fast")
    assert [sc["mesh"]["shift"] for sc in scenes] == [0.0, 0.05e-6, 0.1e-6]
    assert [sc["meta"]["mesh_shift_m"] for sc in scenes] == [0.0, 0.05e-6, 0.1e-6]
    assert all(sc["mesh"]["surface_element"] == 0.4e-6 for sc in scenes)


def test_sweep_scene_table_overrides_the_pipeline_scene_for_that_sweep_only(tmp_path):
    """A sweep's own ``scene`` table is merged after the pipeline's ``[scene]`` (a longer
    wall-time budget for its fine meshes, say); other sweeps keep the pipeline's; an
    unknown sweep key is an error naming the file, the sweep and the key."""
    from afmconfocal.workflow.pipeline import expand_sweep

    p = tmp_path / "two.toml"
    p.write_text('[scene]\nsolver = { rtol = 1e-4, max_wall_time = 900 }\n'
                 '[[sweep]]\nname = "coarse"\nsigma_max = [5.5e3]\n'
                 '[[sweep]]\nname = "fine"\nsigma_max = [5.5e3]\nsurface_element = [0.2e-6]\n'
                 'scene = { solver = { max_wall_time = 3600 }, loading = { stop = "peak" } }\n')
    pl = load_pipeline(p)
    coarse, fine = (expand_sweep(sw, prony=None, level="fast", scene=pl.scene)[0]
                    for sw in pl.sweeps)
    assert coarse["solver"]["max_wall_time"] == 900 and fine["solver"]["max_wall_time"] == 3600
    assert coarse["solver"]["rtol"] == fine["solver"]["rtol"] == 1e-4
    assert fine["loading"]["stop"] == "peak" and coarse["loading"].get("stop") != "peak"
    assert fine["loading"]["depth"] == coarse["loading"]["depth"] > 0  # merged, not replaced
    bad = tmp_path / "bad.toml"
    bad.write_text('[[sweep]]\nname = "typo"\nsigma_maxx = [3e3]\n')
    with pytest.raises(ValueError, match=r"bad\.toml: \[sweep 1 \(typo\)\] sigma_maxx: unknown "
                                         r"key 'sigma_maxx'; did you mean 'sigma_max'"):
        load_pipeline(bad)


def test_expected_outcomes_match_scenes_and_judge_the_fold_before_the_peak(tmp_path):
    """``[[expect]]`` rows match scenes by sweep and parameters (within 1e-6) and compare
    the expected fold with ``fold_before_peak`` (not a fold after the peak)."""
    from afmconfocal.workflow.pipeline import expected_outcomes
    from afmconfocal.workflow.report import SimulatedCurve

    def sim(name, sigma, W, before, visco=False):
        meta = {"sweep": name, "sigma_max_Pa": sigma, "W_ad_J_m2": W, "d_over_R": 0.4,
                "v_m_per_s": 1e-6, "effects": ["viscoelastic"] if visco else ["elastic"],
                "level": "converged"}  # a level that classifies folds
        summ = {"fold_before_peak": before, "fold_detected": True, "F_peak_N": 4e-7,
                "fold_size_at_peak_m": 2e-6 if before else 0.0}
        return SimulatedCurve(f"{name}-{sigma}", meta, summ, np.zeros(1), np.zeros(1))

    sims = [sim("c", 2.5e3, 2.5e-3, False), sim("c", 5.5e3, 5.5e-3, True),
            sim("e", 3e3, 1e-3, False), sim("e", 3e3, 15e-3, True),
            sim("v", 20e3, 20e-3, True, visco=True)]
    expect = [{"sweep": "c", "sigma_max": 2.5e3 * (1 + 1e-9), "fold": False},
              {"sweep": "c", "sigma_max": 5.5e3, "fold": True},
              {"sweep": "e", "fold": False, "source": "Fig. 5e"},
              {"sweep": "v", "viscoelastic": False, "fold": True},
              {"sweep": "c", "sigma_max": 8e3, "fold": True}]
    df = expected_outcomes(expect, sims)
    assert list(df.scene) == ["c-2500.0", "c-5500.0", "e-3000.0", "e-3000.0", "", ""]
    assert list(df.agrees) == [True, True, True, False, None, None]
    assert list(df.W_ad_J_m2[2:4]) == [1e-3, 15e-3] and df.source[3] == "Fig. 5e"
    bad = tmp_path / "bad.toml"
    bad.write_text('[[expect]]\nsweep = "c"\nsigma = 3e3\nfold = true\n')
    with pytest.raises(ValueError,
                       match=r"\[expect 1\] sigma: needs fold.*unknown keys \['sigma'\]"):
        load_pipeline(bad)
    pl = load_pipeline(Path(__file__).parents[2] / "pipelines" / "paper_fig5.toml")
    assert {e["source"] for e in pl.expect} >= {"Fig. 5c", "Fig. 5e", "Supplementary Note 2"}


def test_report_draws_the_mesh_convergence_and_its_cost(tmp_path):
    """A convergence table gives the F_peak / fold size / wall-time figure in the page
    and the table with its status column (a run cut by the wall-time budget)."""
    import pandas as pd
    from PIL import Image

    from afmconfocal.workflow.report import ReportData, write_report

    cv = pd.DataFrame({
        "sweep": ["a"] * 3 + ["b"] * 2, "surface_element_m": [4e-6, 1e-6, 0.4e-6, 1e-6, 0.4e-6],
        "F_peak_N": [4e-7, 3.9e-7, 3.91e-7, 7e-7, 7.3e-7],
        "fold_size_at_peak_m": [0, 0, 0, 2e-6, 2.8e-6],
        "wall_time_s": [5.0, 30.0, 200.0, 60.0, 900.0],
        "status": ["completed"] * 4 + ["stopped at t = 30 s: wall-time budget of 900 s reached"]})
    page = write_report(ReportData(title="conv", convergence=cv), tmp_path)
    png = tmp_path / "mesh_convergence.png"
    assert png.is_file() and Image.open(png).size[0] > 500
    text = page.read_text()
    assert text.count("<img") == 1 and "wall-time budget of 900 s" in text
    # an ensemble (mesh_shift): several runs per size, the line through their medians
    ens = pd.DataFrame({"sweep": ["e"] * 4, "surface_element_m": [0.4e-6] * 3 + [0.25e-6],
                        "mesh_shift_m": [0, 5e-8, 1e-7, 0],
                        "F_peak_N": [7e-7, 7.1e-7, 7.9e-7, 6e-7],
                        "fold_size_at_peak_m": [1e-6, 3e-6, 5.7e-6, 2e-6],
                        "wall_time_s": [80.0, 90.0, 95.0, 600.0], "status": ["completed"] * 4})
    write_report(ReportData(title="ens", convergence=ens), tmp_path / "ens")
    assert Image.open(tmp_path / "ens" / "mesh_convergence.png").size[0] > 500


def test_report_sigma_figure_draws_only_sweeps_that_vary_sigma(tmp_path):
    from afmconfocal.workflow.report import ReportData, SimulatedCurve, _fig_sigma

    def sim(sweep, sigma):
        return SimulatedCurve(sweep, {"sweep": sweep, "sigma_max_Pa": sigma},
                              {"F_peak_N": sigma * 1e-10, "fold_size_at_peak_m": 1e-6},
                              np.zeros(1), np.zeros(1))

    one_each = ReportData(title="t", simulated=[sim("a", 3e3), sim("b", 5e3)])
    assert _fig_sigma(one_each, tmp_path / "none.png") is None
    two = ReportData(title="t", simulated=[sim("a", 3e3), sim("a", 5e3), sim("b", 4e3)])
    assert _fig_sigma(two, tmp_path / "s.png").is_file()
