"""Fit the interface of a lab folder, a pipeline or a ``measurements.json``: one call.

:func:`fit_interface` writes into ``out``:

* ``measurements.json``: what was fitted (:mod:`afmconfocal.fit.measurement`);
* ``store/``: the simulated scenes by hash (unless ``store`` names another store);
* ``fit_state.json``: the evaluations so far, rewritten after each step;
* ``fit_interface.json``: the answer (schema in :mod:`afmconfocal.fit.result`);
* ``misfit_map.png``, ``best_fit.png`` and ``fit_interface.html`` (the report section as
  a page of its own).

A fit that is killed is resumed by running it again with the same settings: its earlier
steps are replayed from the store (nothing is simulated again) and it goes on from there.
"""

from __future__ import annotations

import json
from pathlib import Path

from afmconfocal.fit.config import FitConfig, fit_config
from afmconfocal.fit.measurement import (
    MEASUREMENTS_SCHEMA,
    Measurements,
    load_measurements,
    measurements_from_batch,
)
from afmconfocal.fit.result import FitResult
from afmconfocal.fit.step import batch_radius, fit_measurements, pipeline_config
from afmconfocal.util.atomic import output_lock

__all__ = ["fit_interface", "fit_measurements", "measurements_from_folder", "from_pipeline",
           "pipeline_config"]


def _is_measurements(path: Path) -> bool:
    try:
        return json.loads(path.read_text()).get("schema") == MEASUREMENTS_SCHEMA
    except (OSError, ValueError, AttributeError):
        return False


def measurements_from_folder(data: Path, out: Path, cfg: FitConfig) -> Measurements:
    """``measurements.json`` of ``data`` (a file or the folder's), else the batch of the lab
    folder ``data`` (into ``out/batch``, its analysis cached in ``out/cache``)."""
    data = Path(data)
    if data.is_file() and _is_measurements(data):
        return load_measurements(data)
    if data.is_dir() and (data / "measurements.json").is_file() and _is_measurements(
            data / "measurements.json"):
        return load_measurements(data / "measurements.json")
    if not data.exists():
        raise ValueError(f"{data}: no such file or folder")
    from afmconfocal.workflow.batch import run_batch

    b = run_batch(data, out / "batch", jobs=cfg.jobs, plots=False, progress=False,
                  cache=out / "cache" / "analysis")
    return measurements_from_batch(b.result, max_points=cfg.max_points,
                                   radius_m=batch_radius(b.result, data), source=str(data))


def from_pipeline(path: Path, **override) -> tuple[Path, FitConfig]:
    """The lab folder and the :class:`FitConfig` of a pipeline file (:func:`pipeline_config`).
    """
    from afmconfocal.workflow.pipeline import load_pipeline

    pl = load_pipeline(path)
    if pl.data is None:
        raise ValueError(f"{path}: [pipeline] data is needed to fit the interface")
    return pl.data, pipeline_config(pl, **override)


def fit_interface(source: str | Path, out: str | Path, cfg: FitConfig | None = None, *,
                  store: str | Path | None = None, plots: bool = True,
                  override: dict | None = None) -> FitResult:
    """Fit (σ_max, δ_f) to a lab folder, a ``measurements.json`` or a pipeline file.

    Parameters
    ----------
    source : str or Path
        A pipeline TOML (its ``[fit_interface]`` table and data folder; ``cfg`` is then
        not used), a lab folder, or a ``measurements.json`` (or a folder with one).
    out : str or Path
        Output folder (locked while the fit writes it).
    cfg : FitConfig, optional
        Settings (default :class:`FitConfig`).
    store : str or Path, optional
        Scene store (default ``out/store``).
    override : dict, optional
        :class:`FitConfig` fields that replace those of ``cfg`` or of the pipeline's table
        (None values ignored; checked as the table's keys are).

    Raises
    ------
    ValueError
        No lateral test, bad settings (a :class:`fem.problem.spec.SceneError` names the
        table and key), or every simulation failed.
    """
    source, out = Path(source), Path(out)
    override = {k: v for k, v in (override or {}).items() if v is not None}
    if source.suffix == ".toml" and source.is_file():
        data, cfg = from_pipeline(source, **override)
    else:
        base = (cfg or FitConfig()).to_dict()
        data, cfg = source, fit_config({k: v for k, v in {**base, **override}.items()
                                        if k not in ("initial",) or v is not None},
                                       source="fit-interface options")
    out.mkdir(parents=True, exist_ok=True)
    with output_lock(out):
        meas = measurements_from_folder(data, out, cfg)
        meas.save(out / "measurements.json")
        res = fit_measurements(meas, store or out / "store", cfg,
                               state=out / "fit_state.json")
        res.save(out / "fit_interface.json")
        if plots:
            from afmconfocal.fit.report_section import write_section

            write_section(res, out, store or out / "store")
    return res
