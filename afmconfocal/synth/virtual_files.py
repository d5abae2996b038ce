"""The sample data's lateral tests, stacks and normal curves: a virtual lab of fem results.

Four small fem runs are shipped, trimmed to what the virtual instruments need
(:func:`afmconfocal.virtual.result.write_trimmed_result`), in ``fem_results/`` beside this
module: two interfaces (``strong``: σ_max = 8 kPa, folds before the peak; ``weak``:
σ_max = 2.5 kPa, no fold), each at d/R = 0.4 and 0.2, δ_f = 2 µm, elastic G = 1.89 kPa,
80 × 30 µm substrate, 1 µm surface elements, stopped 25 % after the static-friction peak.
:func:`generate` (``afmconfocal synth --only virtual``) records them with the virtual lab
(:func:`afmconfocal.virtual.write_virtual_lab`, seed ``seed``) into the sample folder:
``NAME_lateral.jpk-force``, ``NAME_normal.jpk-force``, ``NAME_confocal.tif`` (one frame
per µm of stage travel from the start of the slide) with ``NAME_confocal.frames.csv``,
``NAME_rheometer.tsv``, ``calibration_glass.jpk-force``, ``probe.json`` and
``virtual.json``, each data file with its ``.truth.json``. fem is not run: every byte
follows from the shipped results and the seed.

The scenes are :func:`sample_scenes`: :func:`afmconfocal.simulate.make_scene` at the
``fast`` level with :data:`SCENE` merged in, the same fem tables as the ``[scene]`` of
``pipelines/sample.toml`` (a test checks it), so that the README's main job simulates the
physics the files were recorded from. :func:`make_fem_results` reruns fem and rewrites
``fem_results/`` (``python -m afmconfocal.synth.virtual_files``; about 3 minutes).
"""

from __future__ import annotations

from pathlib import Path

from afmconfocal.simulate import Effects, make_scene
from afmconfocal.simulate.scenes import merge_scene

__all__ = ["SCENE", "INTERFACES", "D_OVER_R", "FEM_RESULTS", "sample_scenes",
           "make_fem_results", "generate"]

#: The shipped, trimmed fem results (one folder per scene name).
FEM_RESULTS = Path(__file__).with_name("fem_results")

#: fem tables merged into every sample scene (the ``[scene]`` of pipelines/sample.toml).
SCENE: dict[str, dict] = {
    "geometry": {"substrate_width": 80e-6, "substrate_thickness": 30e-6},
    "material": {"bulk_ratio": 2000},
    "loading": {"stop": "peak"},
    "mesh": {"surface_element": 1e-6, "growth": 1.25, "max_element": 3e-6,
             "fine_margin": 3e-6, "fine_depth": 5e-6},
    "solver": {"initial_increment": 0.2, "max_increment": 0.025, "rtol": 1e-4,
               "min_increment": 1e-9, "max_iterations": 20},
    "interface": {"tangent": "implex"},
    "damping": {"max_scale": 64},
    "output": {"snapshot_interval": 0.5e-6},
}

#: Interface strength σ_max (Pa) of each sample interface (δ_f = :data:`DELTA_F`).
INTERFACES: dict[str, float] = {"strong": 8e3, "weak": 2.5e3}
#: Final separation of the cohesive law, m.
DELTA_F = 2e-6
#: Indentation depths of the sample tests.
D_OVER_R = (0.4, 0.2)
#: Slide speed, m/s; slide distance (the runs stop 25 % after the peak), m.
SPEED = 1e-6
SLIDE = 30e-6
#: Numerical damping factor through the snaps (fem's ``[damping] factor``).
DAMPING = 0.05
#: Stored snapshots: every 2nd of fem's 0.5 µm ones (one stack frame per µm of travel).
EVERY = 2


def sample_scenes() -> dict[str, dict]:
    """The fem scene of each sample result, by name (``strong_dR0.4`` …)."""
    out = {}
    for itf, sigma in INTERFACES.items():
        for dR in D_OVER_R:
            name = f"{itf}_dR{dR:g}"
            sc = make_scene(d_over_R=dR, v=SPEED, level="fast", slide_distance=SLIDE,
                            effects=Effects(sigma_max=sigma, delta_f=DELTA_F,
                                            damping=DAMPING), name=name)
            out[name] = merge_scene(sc, SCENE, source=f"sample scene {name}")
    return out


def make_fem_results(dest: str | Path = FEM_RESULTS, *, store: str | Path | None = None,
                     jobs: int = 2) -> list[Path]:
    """Run fem on :func:`sample_scenes` and write the trimmed results into ``dest``.

    Parameters
    ----------
    dest : str or Path
        Folder of the trimmed results (default: the shipped ones).
    store : str or Path, optional
        Scene store to run in (default: a temporary folder).
    jobs : int
        Worker processes.

    Returns
    -------
    list of Path
        The result folders written.
    """
    import tempfile

    from afmconfocal.simulate import run_scenes
    from afmconfocal.simulate.store import SceneStore, scene_hash
    from afmconfocal.virtual.result import load_result, write_trimmed_result

    scenes = sample_scenes()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(store) if store is not None else Path(tmp)
        rep = run_scenes(list(scenes.values()), root, jobs=jobs)
        if rep.failed:
            raise RuntimeError(f"sample scenes failed: {rep.failed}")
        st = SceneStore(root)
        out = []
        for name, sc in scenes.items():
            res = load_result(st.path(scene_hash(sc)))
            out.append(write_trimmed_result(res, Path(dest) / name, every=EVERY))
    return out


def generate(out_dir: Path, seed: int = 0) -> list[Path]:
    """Record the shipped fem results with the virtual lab into ``out_dir`` (no fem run).

    Returns
    -------
    list of Path
        Every file written.
    """
    from afmconfocal.virtual import write_virtual_lab
    from afmconfocal.virtual.result import load_result

    results = []
    for name in sample_scenes():
        r = load_result(FEM_RESULTS / name)
        results.append(r)
    return write_virtual_lab(results, out_dir, seed=seed)


if __name__ == "__main__":  # rerun fem for the shipped results (minutes)
    for p in make_fem_results():
        print(p)
