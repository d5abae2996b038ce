"""The README's main job on the virtual sample: measurement and simulation agree, a rerun
simulates nothing, and its outputs match the committed golden files.

The main job (``afmconfocal run pipelines/sample.toml``) is run once for the module (four
fem scenes at 1 µm elements: 1-3 minutes on 2 cores). Golden files:
``tests/data/golden_main/`` (see its README; regenerate with
``AFMCONFOCAL_WRITE_GOLDEN=1 python -m pytest tests/analysis/test_main_job.py``).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest
from golden import assert_same_text

from afmconfocal.workflow.pipeline import interface_for, lateral_scenes, load_pipeline

REPO = Path(__file__).resolve().parents[2]
PIPE = REPO / "pipelines" / "sample.toml"
SAMPLE = REPO / "sample_data"
GOLDEN = REPO / "tests" / "data" / "golden_main"
WRITE = os.environ.get("AFMCONFOCAL_WRITE_GOLDEN") == "1"
#: Analysis outputs (batch table, confocal frames, Prony fit): the same arithmetic on the
#: same committed files, so only a CPU's last-digit rounding, amplified a little by the
#: iterative fits, may differ.
RTOL_ANALYSIS = 1e-9
#: fem summaries: a Newton path with line search, cutbacks and fold events may take another
#: increment sequence when the residual rounds differently (another CPU's SIMD paths, or a
#: measured d/R that moved in its last digit), which moves F_peak and x_peak by far less
#: than the solver's rtol = 1e-4 of the sample scenes; the tolerance is that rtol.
RTOL_FEM = 1e-4
#: The summary keys compared (not wall times, increments or cutbacks: they vary by machine).
FEM_KEYS = ("F_peak_N", "x_peak_m", "F_normal_end_of_hold_N", "fold_detected",
            "fold_before_peak", "fold_size_at_peak_m", "fold_nucleation_x_m", "dofs",
            "elements")
CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                 if shutil.which(n)), None)


@pytest.fixture(scope="module")
def main_job(tmp_path_factory):
    from afmconfocal.workflow.pipeline import run_pipeline

    out = tmp_path_factory.mktemp("main") / "sample"
    t0 = time.perf_counter()
    first = run_pipeline(PIPE, out, progress=False)
    t1 = time.perf_counter()
    again = run_pipeline(PIPE, out, progress=False)
    t2 = time.perf_counter()
    return {"out": out, "first": first, "again": again, "wall_s": (t1 - t0, t2 - t1)}


def test_pipeline_scenes_are_the_physics_the_files_were_recorded_from(tmp_path):
    """The pipeline's [scene] is the sample scenes' fem tables, each lateral test gets its
    interface, and with the true d/R, v and G the pipeline builds the shipped scenes."""
    from afmconfocal.synth.virtual_files import FEM_RESULTS, SCENE, sample_scenes

    pl = load_pipeline(PIPE)
    assert pl.scene == SCENE
    shipped = sample_scenes()
    rows = []
    for name, sc in shipped.items():
        lat = SAMPLE / f"{name}_lateral.jpk-force"
        spec, _ = interface_for(lat, pl.simulate, pl.data)
        assert spec["sigma_max"] == sc["interface"]["sigma_max"], name
        assert spec["delta_f"] == sc["interface"]["delta_f"], name
        truth = json.loads((FEM_RESULTS / name / "scene.json").read_text())
        rows.append({"file": str(lat), "kind": "lateral", "error": "",
                     "d_over_R": truth["meta"]["d_over_R"],
                     "v_m_per_s": truth["loading"]["slide_speed"], "x_peak_m": 5e-6})
    prony = tmp_path / "fit.json"  # G_inf of the fit: the scenes' G
    prony.write_text(json.dumps({"G_inf_Pa": 1.89e3}))
    scenes, made_for = lateral_scenes(pl, pd.DataFrame(rows), prony)
    assert made_for == [f"{n}_lateral.jpk-force" for n in shipped]
    for sc, (name, want) in zip(scenes, shipped.items(), strict=True):
        for table in ("geometry", "material", "loading", "mesh", "boundary", "solver",
                      "interface", "damping", "output"):
            assert sc[table] == want[table], (name, table)


def test_rerun_simulates_nothing(main_job):
    first, again = main_job["first"], main_job["again"]
    assert first.failures == 0 and first.scenes_failed == 0
    assert first.scenes_simulated + first.scenes_reused == 4
    assert again.scenes_simulated == 0 and again.scenes_reused == 4
    print(f"main job wall time: first {main_job['wall_s'][0]:.1f} s, "
          f"rerun {main_job['wall_s'][1]:.1f} s")


def test_measured_and_simulated_agree(main_job):
    """Every lateral test's scene reached its peak; F_peak within 3 %, x_peak within
    0.3 µm, and the fold outcome measured by the confocal stack equals the simulated one,
    with at least one folding and one non-folding test."""
    ag = pd.read_csv(main_job["out"] / "agreement.csv")
    assert sorted(ag.file) == sorted(f"{n}_lateral.jpk-force" for n in
                                     ("strong_dR0.2", "strong_dR0.4", "weak_dR0.2",
                                      "weak_dR0.4"))
    assert (ag.status == "peak reached").all(), ag.status.tolist()
    assert ag["F_peak error (%)"].abs().max() <= 3.0
    assert ag["x_peak difference (µm)"].abs().max() <= 0.3
    # the RMS difference of F_L(x) up to the peak: noise and the small d/R, G errors
    assert (ag["RMS ΔF_L to the peak (% of F_peak)"] < 5.0).all()
    assert ag.agrees.all()
    strong = ag[ag.file.str.startswith("strong")]
    weak = ag[ag.file.str.startswith("weak")]
    assert strong["fold simulated"].all() and not weak["fold simulated"].any()
    assert (ag["fold measured"] == ag["fold simulated"]).all()
    assert ag["stack"].tolist() == [f.replace("_lateral.jpk-force", "_confocal.tif")
                                    for f in ag.file]
    # the simulated scenes against fem's own runs the files were recorded from
    manifest = json.loads((SAMPLE / "virtual.json").read_text())
    fem = {e["result"] + "_lateral.jpk-force": e["F_peak_N"] for e in manifest["results"]}
    for _, row in ag.iterrows():
        assert row["F_peak simulated (nN)"] == pytest.approx(fem[row.file] * 1e9, rel=0.03)


def _golden_outputs(out: Path) -> dict[str, str]:
    """The main job's outputs as text: the batch table (file names relative to the data
    folder), each stack's frames.csv, the Prony fit and the fem summaries by lateral test."""
    table = pd.read_csv(out / "batch" / "curves.csv")
    table["file"] = [Path(f).resolve().relative_to(SAMPLE.resolve()).as_posix()
                     for f in table.file]
    texts = {"curves.csv": table.to_csv(index=False)}
    for frames in sorted((out / "confocal").glob("*/frames.csv")):
        texts[f"frames_{frames.parent.name}.csv"] = frames.read_text()
    fit = json.loads((out / "prony" / "fit.json").read_text())
    fit.pop("provenance", None)  # the source path, program version and time
    fit.get("fit", {}).pop("elapsed_s", None)  # the fit's wall time
    texts["prony_fit.json"] = json.dumps(fit, indent=1, sort_keys=True)
    scenes = {}
    for sj in sorted((out / "store").glob("*/summary.json")):
        s = json.loads(sj.read_text())
        # by lateral test and level (the accuracy section reruns one at the next finer level)
        scenes[f"{s['meta']['name']} @ {s['meta'].get('level')}"] = {
            k: s.get(k) for k in FEM_KEYS}
    texts["scenes.json"] = json.dumps(scenes, indent=1, sort_keys=True)
    return texts


def test_outputs_match_the_golden_files(main_job):
    texts = _golden_outputs(main_job["out"])
    if WRITE:
        GOLDEN.mkdir(parents=True, exist_ok=True)
        for name, text in texts.items():
            (GOLDEN / name).write_text(text)
    committed = sorted(p.name for p in GOLDEN.glob("*") if p.suffix in (".csv", ".json"))
    assert committed == sorted(texts), "golden files differ in number: regenerate them"
    for name, text in texts.items():
        rtol = RTOL_FEM if name == "scenes.json" else RTOL_ANALYSIS
        assert_same_text(text, (GOLDEN / name).read_text(), f"golden_main/{name}", rtol=rtol)


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium not installed (Debian: apt-get install "
                    "chromium; .ci/run installs it)")
def test_agreement_table_read_back_from_the_page(main_job, tmp_path):
    """Headless Chromium renders the main job's report; the agreement table read from its
    DOM holds the numbers of agreement.csv."""
    page = (main_job["out"] / "report" / "index.html").resolve()
    dom = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                          "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
                          "--virtual-time-budget=5000", "--dump-dom", page.as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    rows = read_table(dom, "agreement")
    ag = pd.read_csv(main_job["out"] / "agreement.csv")
    assert rows[0][:4] == ["file", "scene", "status", "F_peak measured (nN)"]
    body = {r[0]: dict(zip(rows[0], r, strict=True)) for r in rows[1:]}
    assert sorted(body) == sorted(ag.file)
    for _, want in ag.iterrows():
        got = body[want.file]
        for col in ("F_peak measured (nN)", "F_peak simulated (nN)", "F_peak error (%)",
                    "x_peak difference (µm)"):
            if pd.isna(want[col]):
                assert got[col] == "", col
            else:
                assert float(got[col]) == pytest.approx(want[col], rel=1e-3, abs=1e-3), col
        assert got["fold measured"] == str(bool(want["fold measured"]))
        assert got["status"] == "peak reached"


def read_table(dom: str, table_id: str) -> list[list[str]]:
    """The header and body rows (cell texts) of the table with ``id=table_id``."""
    m = re.search(rf'<table[^>]*id="{table_id}"[^>]*>(.*?)</table>', dom, re.S)
    assert m, f"no table id={table_id} in the page"
    out = []
    for tr in re.findall(r"<tr[^>]*>(.*?)</tr>", m.group(1), re.S):
        cells = re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", tr, re.S)
        out.append([re.sub(r"<[^>]+>", "", c).strip() for c in cells])
    return out
