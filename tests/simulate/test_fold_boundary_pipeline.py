"""``pipelines/fold_boundary.toml`` (issue 25, point 3): up to date with its generator, and
every sweep's scenes carry their element and cohesive variant into fem."""

import importlib.util
from pathlib import Path

from afmconfocal.workflow.pipeline import expand_sweep, load_pipeline
from fem.problem.scene import Scene, build

ROOT = Path(__file__).resolve().parents[2]


def _generator():
    spec = importlib.util.spec_from_file_location("make_fold_boundary",
                                                  ROOT / "pipelines" / "make_fold_boundary.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_fold_boundary_pipeline_matches_its_generator(tmp_path):
    gen = _generator()
    out = tmp_path / "fold_boundary.toml"
    assert gen.main(["--out", str(out)]) == 0
    assert out.read_text() == (ROOT / "pipelines" / "fold_boundary.toml").read_text()


def test_fold_boundary_pipeline_scenes_carry_element_and_variant():
    gen = _generator()
    pl = load_pipeline(ROOT / "pipelines" / "fold_boundary.toml")
    assert len(pl.sweeps) == 2 * len(gen.VARIANTS) * len(gen.POINTS)
    n = 0
    for sw in pl.sweeps:
        scenes = expand_sweep(sw, prony=None, level=pl.level, scene=pl.scene)
        n += len(scenes)
        element, variant = sw["name"].split("_", 1)[0], sw["name"].split("_", 1)[1]
        variant = variant.rsplit("_", 1)[0]
        sizes = {s["mesh"]["surface_element"] for s in scenes}
        shifts = {s["mesh"]["shift"] for s in scenes}
        assert sizes == {0.4e-6, 0.25e-6} and len(shifts) == 4
        for s in scenes[:1]:
            sc = Scene.from_dict({k: v for k, v in s.items() if k != "meta"})
            assert sc.mesh.element == element
            for key, value in gen.VARIANTS[variant].items():
                assert getattr(sc.interface, key) == value
    assert n == 880
    # one scene of a non-default pair builds with that element and law
    sw = next(s for s in pl.sweeps if s["name"] == "q1p0r_bk_fig5e")
    s = expand_sweep(sw, prony=None, level=pl.level, scene=pl.scene)[0]
    b = build(Scene.from_dict({k: v for k, v in s.items() if k != "meta"}))
    assert b.solid.element == "q1p0r" and b.item("cohesive").law.evolution == "bk"
    assert b.item("cohesive").sigma == 3e3
