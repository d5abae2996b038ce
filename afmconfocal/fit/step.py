"""The fit's core call on measurements in memory, and the pipelines' fit step.

Kept apart from :mod:`afmconfocal.fit.run` (which reads pipeline files) so that
:mod:`afmconfocal.workflow.pipeline` can call the step without an import circle.
"""

from __future__ import annotations

import json
from pathlib import Path

from afmconfocal.fit.config import FitConfig, fit_config
from afmconfocal.fit.measurement import Measurements, measurements_from_batch
from afmconfocal.fit.result import FitResult, make_result
from afmconfocal.fit.search import SearchLog, search
from afmconfocal.util.atomic import write_text

__all__ = ["fit_measurements", "pipeline_config", "fit_for_pipeline", "batch_radius"]


def fit_measurements(meas: Measurements, store: str | Path, cfg: FitConfig, *,
                     state: Path | None = None, on_step=None) -> FitResult:
    """Search and answer for measurements in memory (the library's core call)."""

    def step(log: SearchLog) -> None:
        if state is not None:
            write_text(state, json.dumps({"evaluations": [e.to_dict() for e in
                                                          log.evaluations],
                                          "simulated": log.simulated}, indent=1) + "\n")
        if on_step is not None:
            on_step(log)

    log = search(meas, store, cfg, on_step=step)
    return make_result(meas, cfg, log)


def pipeline_config(pl, **override) -> FitConfig:
    """The :class:`FitConfig` of a loaded pipeline's ``[fit_interface]``: its ``[pipeline]``
    level and jobs unless the table sets them, its ``[scene]`` tables under the fit's own
    ``scene``, then ``override``."""
    table = dict(pl.fit_interface)
    scene = {k: dict(v) for k, v in pl.scene.items()}
    for k, v in table.get("scene", {}).items():
        scene[k] = {**scene.get(k, {}), **v}
    table["scene"] = scene
    table.setdefault("level", pl.level)
    table.setdefault("jobs", pl.jobs)
    return fit_config(table, source=str(pl.path), **override)


def fit_for_pipeline(pl, batch, out: Path, report_dir: Path) -> tuple[FitResult, str]:
    """The pipeline's fit step: the batch's measurements fitted with the pipeline's store
    (``out/store``), outputs in ``out/fit_interface/``; returns the result and the report
    section (its figures drawn into ``report_dir``)."""
    from afmconfocal.fit.report_section import section_html, write_section

    cfg = pipeline_config(pl)
    dest = out / "fit_interface"
    dest.mkdir(parents=True, exist_ok=True)
    meas = measurements_from_batch(batch, max_points=cfg.max_points, source=str(pl.data),
                                   radius_m=batch_radius(batch, pl.data))
    meas.save(dest / "measurements.json")
    res = fit_measurements(meas, out / "store", cfg, state=dest / "fit_state.json")
    res.save(dest / "fit_interface.json")
    write_section(res, dest, out / "store")
    return res, section_html(res, report_dir, out / "store")


def batch_radius(batch, data: Path) -> float | None:
    """The probe radius of the batch's first lateral test (its ``probe.json``), m."""
    from afmconfocal.workflow.batch import probe_radius

    lat = batch.table[batch.table.kind == "lateral"]
    return probe_radius(Path(lat.file.iloc[0]), data, None) if len(lat) else None
