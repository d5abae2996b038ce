"""The batch recognises indentation, adhesion, lateral and calibration curves and fits maps."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from afmconfocal.workflow.batch import COLUMNS, run_batch

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"

#: Expected kind of every real shared file that loads with its calibration (the rule:
#: adhesion only when the approach jumps in, see afmconfocal.indentation.classify).
REAL_KINDS = {
    "fmt-jpk-fd_spot3-0192.jpk-force": "indentation",
    "fmt-jpk-fd_flipsign_2015.05.22-15.31.49.352.jpk-force": "indentation",
    "force-save-example.jpk-force": "indentation",
    "fmt-jpk-cc_pr14-brain-2021.06.30.jpk-force": "indentation",  # creep compliance
    "fmt-jpk-sr_cell1-0008.jpk-force": "indentation",  # stress relaxation
    "fmt-jpk-fd_map2x2_extracted.jpk-force-map": "indentation",
    "fmt-jpk-fd_map-data-reference-points.jpk-force-map": "indentation",
    "fmt-jpk-fd_2020.02.07-16.29.05.036.jpk-qi-data": "indentation",
    "fmt-jpk-fd_qi-data-2021.04.13.jpk-qi-series": "indentation",
    "force-save-2016.06.15-13.17.08.jpk-force": "indentation",
}


@pytest.fixture(scope="module")
def sample_batch(tmp_path_factory):
    out = tmp_path_factory.mktemp("batch")
    s = run_batch(SAMPLE, out, progress=False, plots=True)
    return s, pd.read_csv(out / "curves.csv"), out


def _expected(name: str) -> str | None:
    for prefix, kind in (("adhesion_", "adhesion"), ("calibration_", "calibration"),
                         ("lateral_", "lateral"), ("indentation_", "indentation"),
                         ("map_", "indentation")):
        if name.startswith(prefix):
            return kind
    for suffix, kind in (("_lateral.jpk-force", "lateral"), ("_normal.jpk-force", "adhesion")):
        if name.endswith(suffix):  # the virtual lab's lateral tests and normal curves
            return kind
    return None


def test_sample_kinds(sample_batch):
    s, table, _ = sample_batch
    assert list(table.columns) == COLUMNS
    assert s.failed == []
    for _, row in table.iterrows():
        want = _expected(Path(row.file).name)
        if want is not None:
            assert row.kind == want, row.file
    assert s.kinds["indentation"] == 17 and s.kinds["adhesion"] == 6 + 4


def test_sample_indentation_values(sample_batch):
    _, table, out = sample_batch
    ind = table[table.kind == "indentation"]
    truth = json.loads((SAMPLE / "indentation_hertz.jpk-force.truth.json").read_text())
    assert np.isfinite(ind.E_Pa).all() and (ind.model == "hertz").all()
    np.testing.assert_allclose(ind.E_Pa, truth["youngs_modulus_Pa"], rtol=0.01)
    assert (ind.E_err_Pa < 0.01 * ind.E_Pa).all()
    assert (ind.indentation_max_m > 0.5e-6).all()
    # adhesion rows keep their JKR analysis and get E from a JKR fit of the approach
    adh = table[table.kind == "adhesion"]
    assert np.isfinite(adh.W_ad_J_m2).all() and (adh.model == "jkr").all()
    for _, row in adh.iterrows():
        t = json.loads(Path(row.file + ".truth.json").read_text())
        assert row.E_Pa / 0.75 == pytest.approx(t["E_star_Pa"], rel=0.03), row.file
    maps = out / "maps"
    csv = pd.read_csv(maps / "map_4x4_tilted.jpk-force-map.modulus.csv")
    assert len(csv) == 16 and set(zip(csv.grid_x, csv.grid_y, strict=True)) == {
        (x, y) for x in range(4) for y in range(4)}
    assert (maps / "map_4x4_tilted.jpk-force-map.modulus.png").stat().st_size > 10_000
    assert len(list((out / "plots").glob("indentation_hertz*.png"))) == 1


def test_kind_flag_overrides(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    for name in ("indentation_hertz.jpk-force", "adhesion_jkr_w10_e200k.jpk-force"):
        shutil.copy(SAMPLE / name, folder / name)
    (folder / "probe.json").write_text(json.dumps({"radius_m": 8.5e-6}))
    t = {}
    for kind in ("indentation", "adhesion"):
        run_batch(folder, tmp_path / kind, progress=False, plots=False, kind=kind)
        t[kind] = pd.read_csv(tmp_path / kind / "curves.csv")
    assert (t["indentation"].kind == "indentation").all()
    assert np.isfinite(t["indentation"].E_Pa).all()
    assert (t["adhesion"].kind == "adhesion").all()
    with pytest.raises(ValueError, match="kind must be"):
        run_batch(folder, tmp_path / "bad", progress=False, plots=False, kind="hertz")
    with pytest.raises(ValueError, match="unknown indentation model"):
        run_batch(folder, tmp_path / "bad", progress=False, plots=False,
                  indentation={"model": "pyramid"})


def test_sphere_model_and_no_radius(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(SAMPLE / "indentation_hertz.jpk-force", folder)
    s = run_batch(folder, tmp_path / "none", progress=False, plots=False)
    row = pd.read_csv(tmp_path / "none" / "curves.csv").iloc[0]
    assert s.failed and "no probe radius" in row.error
    run_batch(folder, tmp_path / "sph", progress=False, plots=False, radius=8.5e-6,
              indentation={"model": "sneddon_sphere"})
    row = pd.read_csv(tmp_path / "sph" / "curves.csv").iloc[0]
    # Hertz data read with the exact sphere: E a little higher (δmax/R = 0.1: +1.2 %)
    assert row.model == "sneddon_sphere" and 1.005 < row.E_Pa / 10e3 < 1.02


def test_real_files_kinds(jpk_dir, tmp_path):
    folder = tmp_path / "real"
    folder.mkdir()
    for name in REAL_KINDS:
        shutil.copy(jpk_dir / name, folder / name)
    s = run_batch(folder, tmp_path / "out", progress=False, plots=False, radius=10e-6)
    table = pd.read_csv(tmp_path / "out" / "curves.csv")
    for name, kind in REAL_KINDS.items():
        rows = table[table.file.str.endswith(name)]
        assert len(rows) >= 1 and (rows.kind == kind).all(), (name, list(rows.kind))
    ind = table[table.kind == "indentation"]
    fitted = ind[np.isfinite(ind.E_Pa)]
    # every curve is fitted; the cell curves give moduli in the soft-matter range (0.1–100 kPa)
    assert len(fitted) == 18
    assert ((fitted.E_Pa > 100) & (fitted.E_Pa < 1e5)).sum() >= 12
    assert s.kinds.get("adhesion", 0) == 0
