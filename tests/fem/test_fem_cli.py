"""``fem run`` / ``fem plot`` end to end on a coarse scene."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from fem.apps.cli import main
from fem.problem.scene import load_scene

SCENES = Path(__file__).resolve().parents[2] / "fem" / "scenes"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("femrun")
    text = (SCENES / "quick.toml").read_text().replace("slide_distance = 4e-6",
                                                         "slide_distance = 1.5e-6")
    scene = tmp / "scene.toml"
    scene.write_text(text + "\n[output]\nsnapshot_interval = 0.5e-6\n")
    assert main(["run", str(scene), "--out", str(tmp / "out"), "--quiet"]) == 0
    return tmp / "out"


def test_fem_cli_summary_history_and_fields(run_dir):
    s = json.loads((run_dir / "summary.json").read_text())
    for key in ("F_peak_N", "x_peak_m", "F_normal_end_of_hold_N", "dofs", "increments",
                "newton_iterations", "wall_time_s"):
        assert key in s
    assert s["success"] is True
    with open(run_dir / "history.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {"time_s", "x_m", "z_m", "F_normal_N", "F_lateral_N"} <= set(rows[0])
    t = np.array([float(r["time_s"]) for r in rows])
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(3.4 + 17 + 1.5)
    fn = np.array([float(r["F_normal_N"]) for r in rows])
    line = np.array([float(r["F_normal_line_N_per_m"]) for r in rows])
    np.testing.assert_allclose(fn, line * 17e-6, rtol=1e-6)  # total = line force x 17 um
    k_hold = int(np.argmin(abs(t - 20.4)))
    assert s["F_normal_end_of_hold_N"] == pytest.approx(fn[k_hold], rel=1e-6)
    assert s["dofs"] > 1000 and s["newton_iterations"] >= s["increments"]
    with h5py.File(run_dir / "result.h5") as f:
        snaps = f["snapshots"]
        assert len(snaps) >= 4  # end of approach, end of hold, slide snapshots
        g = snaps[sorted(snaps)[-1]]
        n_nodes = f["mesh/points"].shape[0]
        assert g["displacement"].shape == (n_nodes, 2)
        assert g["log_strain_xx"].shape == (f["mesh/cells"].shape[0],)
        assert g["surface"].shape[1] == 2
        assert np.all(np.isfinite(g["pressure"][()]))
        # compressive pressure under the probe, near zero far away
        assert g["pressure"][()].max() > 100.0


def test_fem_cli_plot(run_dir):
    assert main(["plot", str(run_dir)]) == 0
    assert (run_dir / "fig3.png").stat().st_size > 10_000


def test_fem_cli_help_and_module_entry():
    out = subprocess.run([sys.executable, "-m", "fem", "--help"], capture_output=True,
                         text=True, check=True)
    assert "run" in out.stdout and "plot" in out.stdout
    assert main(["run", "does-not-exist.toml", "--out", "x", "--quiet"]) == 2


def test_fem_scene_files_parse():
    for path in SCENES.glob("*.toml"):
        s = load_scene(path)
        assert s.radius == pytest.approx(8.5e-6)
        assert s.shear_modulus == pytest.approx(1.89e3)
