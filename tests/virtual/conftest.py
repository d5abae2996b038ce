"""Small fem runs for the virtual-lab tests (h = 1 um, 80 x 30 um substrate, stop after the
peak; a few seconds each), written as result folders with their scene.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

R = 8.5e-6


def scene_dict(*, d_over_R: float, sigma_max: float, h: float = 1e-6, slide: float = 10e-6,
               damping: float = 0.05, max_increment: float = 0.1) -> dict:
    return {
        "geometry": {"radius": R, "substrate_width": 80e-6, "substrate_thickness": 30e-6},
        "material": {"shear_modulus": 1.89e3, "bulk_ratio": 2000},
        "loading": {"depth": d_over_R * R, "approach_speed": 1e-6, "hold": 17.0,
                    "slide_speed": 1e-6, "slide_distance": slide, "stop": "peak"},
        "mesh": {"surface_element": h, "growth": 1.25, "max_element": 3e-6,
                 "fine_margin": 3e-6, "fine_depth": 5e-6},
        "solver": {"initial_increment": 0.2, "max_increment": max_increment, "rtol": 1e-4,
                   "min_increment": 1e-9, "max_iterations": 20},
        "interface": {"sigma_max": sigma_max, "delta_f": 2e-6, "tangent": "implex"},
        "damping": {"factor": damping, "max_scale": 64},
        "output": {"snapshot_interval": 0.5e-6},
    }


def run_fem(out: Path, scene: dict) -> Path:
    """Run ``scene`` with fem and write the result folder (plus scene.json)."""
    from fem.post.output import Recorder, write_outputs
    from fem.problem.scene import Scene, build
    from fem.solve.solver import run

    sc = Scene.from_dict(scene)
    b = build(sc)
    rec = Recorder(b, sc.output.snapshot_interval)
    res = run(b.model, b.path, b.options, on_converged=rec)
    assert res.success, res.message
    write_outputs(out, b, res, rec)
    (out / "scene.json").write_text(json.dumps(scene, indent=1))
    return out


@pytest.fixture(scope="session")
def fem_results(tmp_path_factory) -> dict[str, Path]:
    """Two non-folding runs at d/R = 0.4 and 0.2 (weak interface, 2.5 kPa)."""
    root = tmp_path_factory.mktemp("fem")
    return {name: run_fem(root / name, scene_dict(d_over_R=dr, sigma_max=2.5e3))
            for name, dr in (("weak_dR0.4", 0.4), ("weak_dR0.2", 0.2))}


@pytest.fixture(scope="session")
def virtual_lab(fem_results, tmp_path_factory) -> Path:
    """The virtual lab's files of :func:`fem_results` (seed 0)."""
    from afmconfocal.virtual import write_virtual_lab

    out = tmp_path_factory.mktemp("lab")
    write_virtual_lab(list(fem_results.values()), out, seed=0)
    return out
