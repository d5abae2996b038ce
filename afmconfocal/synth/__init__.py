"""Deterministic synthetic data generators with ground truth beside the data.

Each generator module registers a function ``generate(out_dir, seed) -> list[Path]``
in :data:`GENERATOR_MODULES` under a short name; ``afmconfocal synth`` runs them.
Everything in ``sample_data/`` is produced by the :data:`SAMPLE_GENERATORS`; its lateral
tests, stacks and normal curves are the virtual lab's records of shipped fem results
(``virtual``). The hand-made lateral signatures (``lateral``) stay for the tests that need
signatures fem does not produce (``afmconfocal synth --only lateral``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path

__all__ = ["GENERATOR_MODULES", "SAMPLE_GENERATORS", "generator", "run_generators"]

#: Generator modules of this package, imported on demand by :func:`generator`.
GENERATOR_MODULES: dict[str, str] = {
    "adhesion": "afmconfocal.synth.adhesion_files",
    "jpk": "afmconfocal.synth.jpk_files",
    "lateral": "afmconfocal.synth.lateral_files",
    "rheology": "afmconfocal.synth.rheology",
    "confocal": "afmconfocal.synth.confocal_stacks",
    "virtual": "afmconfocal.synth.virtual_files",
}
#: The generators of ``sample_data/`` (all but the hand-made lateral signatures).
SAMPLE_GENERATORS: tuple[str, ...] = ("adhesion", "confocal", "jpk", "rheology", "virtual")


def generator(name: str) -> Callable[[Path, int], list[Path]]:
    """Return the ``generate(out_dir, seed)`` function registered under ``name``."""
    try:
        module = importlib.import_module(GENERATOR_MODULES[name])
    except KeyError:
        raise KeyError(
            f"unknown generator {name!r}; known: {', '.join(sorted(GENERATOR_MODULES))}"
        ) from None
    return module.generate



def run_generators(out_dir: Path, names: list[str] | None = None, seed: int = 0) -> list[Path]:
    """Run the named generators (:data:`SAMPLE_GENERATORS` when ``names`` is None) into
    ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name in names or SAMPLE_GENERATORS:
        written.extend(generator(name)(out_dir, seed))
    return written
