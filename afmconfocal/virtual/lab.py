"""Write what the lab's instruments would have recorded of one or more fem runs.

:func:`write_virtual_lab` puts into ``out_dir``, for each result ``NAME`` (the result
folder's name):

* ``NAME_lateral.jpk-force``: the lateral test (:mod:`.lateral`);
* ``NAME_normal.jpk-force``: the normal approach/retract curve (:mod:`.normal`; runs with
  an interface only);
* ``NAME_confocal.tif``: the x-z-t stack, ImageJ hyperstack (:mod:`.confocal`), with
  ``NAME_confocal.frames.csv`` (per-frame truth, SI units) beside it;
* ``NAME_rheometer.tsv``: the substrate's G′, G″ sweep (:mod:`.rheometer`);

and once for the lever: ``calibration_glass.jpk-force`` (friction loops on glass,
:mod:`.calibration`) and ``probe.json`` (``radius_m`` for ``afmconfocal batch``). Every
data file has ``<file>.truth.json`` beside it; ``virtual.json`` lists the files, the
lever (with α) and the microscope. Files the analysis reads hold no truth: α, fem's
F_peak and the fold sizes are only in the truth files. All files are written atomically;
the same results, settings and seed give the same bytes.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.io.jpk.writer import write_jpk_force
from afmconfocal.util.atomic import write_text
from afmconfocal.virtual.calibration import calibration_loops
from afmconfocal.virtual.confocal import render_reference, render_stack
from afmconfocal.virtual.instruments import LEVER, MICROSCOPE, Lever, Microscope
from afmconfocal.virtual.lateral import file_clock_offset_s, lateral_test
from afmconfocal.virtual.normal import normal_curve
from afmconfocal.virtual.result import FemResult, load_result
from afmconfocal.virtual.rheometer import sweep_table

__all__ = ["write_virtual_lab", "INSTRUMENTS", "MANIFEST_SCHEMA"]

#: Instruments :func:`write_virtual_lab` can record.
INSTRUMENTS = ("lateral", "normal", "confocal", "rheometer")
MANIFEST_SCHEMA = "afmconfocal.virtual-lab/1"


def _json(obj) -> str:
    def default(o):
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, Path):
            return str(o)
        raise TypeError(f"not JSON: {type(o).__name__}")

    return json.dumps(obj, indent=1, sort_keys=True, default=default) + "\n"


def _truth(path: Path, truth: dict) -> Path:
    return write_text(path.with_name(path.name + ".truth.json"), _json(truth))


def _stack(out: Path, name: str, result: FemResult, rng: np.random.Generator,
           microscope: Microscope, lever: Lever) -> list[Path]:
    from afmconfocal.synth.confocal_stacks import write_imagej_stack

    frames, rows, dt = render_stack(result, rng, microscope, lever,
                                    clock_offset_s=file_clock_offset_s(result))
    tif = write_imagej_stack(out / f"{name}_confocal.tif", frames, microscope.dx_m,
                             microscope.dz_m, dt)
    csv = write_text(out / f"{name}_confocal.frames.csv",
                     pd.DataFrame(rows).to_csv(index=False, float_format="%.9g"))
    # the surface imaged before the probe touched (the depth's reference level), with noise
    # of its own stream so that the stack and every file after it keep their bytes
    ref_frames, ref_rows = render_reference(result, rng.spawn(1)[0], microscope, lever)
    ref = write_imagej_stack(out / f"{name}_confocal.reference.tif", ref_frames,
                             microscope.dx_m, microscope.dz_m, dt)
    settings = asdict(microscope)
    settings.update(axial_scale=microscope.axial_scale, psf_sigma_x_m=microscope.psf_sigma_x_m,
                    psf_sigma_z_nominal_m=microscope.psf_sigma_z_nominal_m)
    truth = {"kind": "virtual confocal stack", "result": result.name, "frames": len(rows),
             "frame_interval_s": dt, "first_frame_t_s": rows[0]["t_s"],
             "microscope": settings, "frames_csv": csv.name,
             "coordinates": "x from the first column centre; z actual (axial scale applied), "
                            "downward from the first row centre; m; t on the lateral test "
                            "file's clock",
             "fold_size": "half the contour length of the surface stretch enclosed by "
                          "self-contact (fem.physics.folds)"}
    ref_truth = {"kind": "virtual pre-contact reference stack", "result": result.name,
                 "stack": tif.name, "frames": len(ref_rows), "rows": ref_rows,
                 "protocol": "the x-z section imaged before the approach, probe "
                             f"{ref_rows[0]['gap_m'] * 1e6:g} um above the undeformed surface, "
                             "same focus, field of view and microscope as the stack"}
    truth["reference_stack"] = ref.name
    return [tif, csv, _truth(tif, truth), ref, _truth(ref, ref_truth)]


def write_virtual_lab(results: Sequence[str | Path | FemResult], out_dir: str | Path, *,
                      lever: Lever = LEVER, microscope: Microscope = MICROSCOPE,
                      seed: int = 0, instruments: Sequence[str] = INSTRUMENTS) -> list[Path]:
    """Record ``results`` with the virtual instruments into ``out_dir``.

    Parameters
    ----------
    results : sequence of result folders (or loaded :class:`FemResult`)
        Finished fem runs (``summary.json``, ``history.csv``, ``result.h5`` and the scene).
    out_dir : str or Path
        Output folder (created).
    lever, microscope : Lever, Microscope
        The instruments (one lever for every file, so one calibration serves them all).
    seed : int
        Noise seed; result ``i`` draws from ``seed + 1 + i`` and the calibration from
        ``seed``, so adding a result leaves the other files unchanged.
    instruments : sequence of str
        A subset of :data:`INSTRUMENTS` (the calibration is always written).

    Returns
    -------
    list of Path
        Every file written.

    Raises
    ------
    afmconfocal.virtual.ResultError
        A folder that is not a finished fem run (named in the message).
    ValueError
        An unknown instrument, or two results with the same name.
    """
    bad = set(instruments) - set(INSTRUMENTS)
    if bad:
        raise ValueError(f"unknown instruments {sorted(bad)}; known: {', '.join(INSTRUMENTS)}")
    loaded = [r if isinstance(r, FemResult) else load_result(r) for r in results]
    names = [r.name for r in loaded]
    if len(set(names)) != len(names):
        raise ValueError(f"results share a folder name: {names}")
    radii = {r.radius_m for r in loaded}
    if len(radii) > 1:
        raise ValueError(f"results have different probe radii {sorted(radii)}: one lever, "
                         "one probe per virtual lab")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    curve, truth = calibration_loops(np.random.default_rng(seed), lever)
    cal = write_jpk_force(out / "calibration_glass.jpk-force", curve)
    written += [cal, _truth(cal, truth)]
    if loaded:
        written.append(write_text(out / "probe.json", _json(
            {"radius_m": loaded[0].radius_m, "description": "virtual colloidal probe of the "
             "fem results (afmconfocal virtual)"})))
    entries = []
    for i, r in enumerate(loaded):
        rng = np.random.default_rng(seed + 1 + i)
        files: dict[str, list[str]] = {}
        if "lateral" in instruments:
            c, t = lateral_test(r, rng, lever)
            p = write_jpk_force(out / f"{r.name}_lateral.jpk-force", c)
            files["lateral"] = [p.name]
            written += [p, _truth(p, t)]
        if "normal" in instruments:
            made = normal_curve(r, rng, lever)
            if made is not None:
                p = write_jpk_force(out / f"{r.name}_normal.jpk-force", made[0])
                files["normal"] = [p.name]
                written += [p, _truth(p, made[1])]
        if "confocal" in instruments:
            ps = _stack(out, r.name, r, rng, microscope, lever)
            files["confocal"] = [p.name for p in ps[:2]]
            written += ps
        if "rheometer" in instruments:
            text, t = sweep_table(r, rng)
            p = write_text(out / f"{r.name}_rheometer.tsv", text)
            files["rheometer"] = [p.name]
            written += [p, _truth(p, t)]
        entries.append({"result": r.name, "source": r.name, "files": files,
                        "F_peak_N": r.summary.get("F_peak_N"),
                        "x_peak_m": r.summary.get("x_peak_m"), "peak_reached": r.peak_reached,
                        "fold_detected": r.summary.get("fold_detected")})
    lever_d = asdict(lever)
    manifest = {"schema": MANIFEST_SCHEMA, "seed": seed, "lever": lever_d,
                "microscope": asdict(microscope), "calibration": cal.name, "results": entries}
    written.append(write_text(out / "virtual.json", _json(manifest)))
    return written
