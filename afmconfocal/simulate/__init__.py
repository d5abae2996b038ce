"""Simulations for comparison with measurements: scenes, a result store, sweeps.

``afmconfocal`` builds scenes from analysed experiments and hands them to
:mod:`fem` (which never imports afmconfocal); results are stored by a hash of
the scene, so a rerun simulates only new scenes.
"""

from afmconfocal.simulate.engine import SweepReport, run_scenes, simulate
from afmconfocal.simulate.levels import choose_level
from afmconfocal.simulate.scenes import (
    LEVELS,
    PAPER,
    Effects,
    load_scene_file,
    make_scene,
    scene_from_lateral,
    with_level,
)
from afmconfocal.simulate.store import SceneStore, scene_hash

__all__ = ["Effects", "LEVELS", "PAPER", "make_scene", "scene_from_lateral", "with_level",
           "load_scene_file", "scene_hash", "SceneStore", "simulate", "run_scenes",
           "SweepReport", "choose_level"]
