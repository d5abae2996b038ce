"""The surface skin reaches the user (issue 21): ``afmconfocal confocal --skin-thickness-um``,
``afmconfocal batch --skin-thickness-um``, a pipeline's ``[confocal] skin_thickness`` (m),
and the README main job's stated skin.

The stack: three frames of the analytic slit of ``test_confocal_skin_slits`` (a closed 2 µm
slit at the leading contact line, a 0.2 µm skin on every face, the virtual microscope's
PSF, noise-free), written as an HDF5 stack. What is asserted: each way in gives the fold
size the library call (:func:`afmconfocal.confocal.analyse_record` with
``skin_thickness_m``) gives, 0.2-0.45 µm shorter than without the skin; a bad value is
refused with an error naming the flag (or the table and key).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_confocal_skin_slits import DX, DZN, F, R, frame

from afmconfocal.cli import main
from afmconfocal.confocal import analyse_record
from afmconfocal.io.stack import Stack
from afmconfocal.io.stack_hdf5 import write_hdf5_stack
from afmconfocal.workflow.batch import StackOptions, run_batch
from afmconfocal.workflow.pipeline import load_pipeline
from fem.problem.spec import SceneError

REPO = Path(__file__).resolve().parents[2]
SKIN = 0.2e-6


@pytest.fixture(scope="module")
def stack_file(tmp_path_factory) -> Path:
    img = frame([(7.0e-6, 10.0, 2e-6)])
    st = Stack(frames=np.stack([img] * 3), pixel_size_x_m=DX, pixel_size_z_m=DZN,
               frame_times_s=np.arange(3.0), metadata={"axial_scale": F})
    return write_hdf5_stack(tmp_path_factory.mktemp("skin") / "slit_confocal.h5", st)


@pytest.fixture(scope="module")
def library(stack_file) -> dict:
    """The library's fold sizes with and without the skin (no reference: far-field fits,
    as the CLI without --reference)."""
    from afmconfocal.io import load_stack

    st = load_stack(stack_file)
    return {s: analyse_record(st, radius=R, skin_thickness_m=s).table.fold_size_m.to_numpy()
            for s in (None, SKIN)}


def test_library_sizes_differ_by_the_cusp_overshoot(library):
    cusp, skin = library[None], library[SKIN]
    assert np.all(skin > 0) and np.all(cusp > 0)
    assert np.all((cusp - skin >= 0.2e-6) & (cusp - skin <= 0.45e-6))
    assert np.all(np.abs(skin - 2e-6) <= 0.2e-6)   # the analytic truth: 2 µm


def test_cli_skin_thickness_gives_the_library_size(stack_file, library, tmp_path):
    for skin, flag in ((SKIN, ["--skin-thickness-um", "0.2"]), (None, [])):
        out = tmp_path / f"o{skin}"
        rc = main(["confocal", str(stack_file), "--radius", str(R), "--out", str(out),
                   "--quiet", "--no-overlay", *flag])
        assert rc == 0
        got = pd.read_csv(out / "frames.csv").fold_size_m.to_numpy()
        np.testing.assert_allclose(got, library[skin], rtol=1e-5)   # CSV: 6 digits
        assert json.loads((out / "summary.json").read_text())["skin_thickness_m"] == skin


@pytest.mark.parametrize("value, needle", [
    ("2e-7", "in µm"),            # metres typed where µm are meant
    ("-0.1", "[0, 2)"), ("5", "[0, 2)"), ("nan", "[0, 2)")])
def test_cli_bad_skin_thickness_is_refused(stack_file, tmp_path, capsys, value, needle):
    rc = main(["confocal", str(stack_file), "--out", str(tmp_path / "o"), "--quiet",
               "--skin-thickness-um", value])
    err = capsys.readouterr().err
    assert rc == 2
    assert "--skin-thickness-um" in err and needle in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "frames.csv").exists()


def test_cli_help_names_the_unit(capsys):
    with pytest.raises(SystemExit):
        main(["confocal", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--skin-thickness-um UM" in text
    assert "unlabelled skin of the PDMS surface in µm" in text


def test_batch_passes_the_skin_and_keys_its_cache_by_it(stack_file, library, tmp_path):
    """The batch's stack analysis with StackOptions equals the library call; the analysis
    cache does not hand the skin-free analysis to a run with a skin (and back)."""
    cache = tmp_path / "cache"
    runs = [(None, StackOptions()), (SKIN, StackOptions(SKIN)), (None, None),
            (None, StackOptions(SKIN, files="other_*"))]
    for n, (skin, opts) in enumerate(runs):
        s = run_batch(stack_file.parent, tmp_path / f"b{n}", jobs=1, plots=False,
                      progress=False, cache=cache, confocal=opts)
        scan = s.result.stacks[str(stack_file)]
        np.testing.assert_allclose(scan.frames.fold_size_m.to_numpy(), library[skin],
                                   rtol=1e-9)
        assert scan.skin_thickness_m == skin
    assert scan.cached   # the last run (skin not matching the glob): the first's analysis


def test_batch_cli_skin_thickness(stack_file, library, tmp_path, capsys):
    from afmconfocal.workflow.batch import analyse_stack_file

    rc = main(["batch", str(stack_file.parent), "--out", str(tmp_path / "b"), "--no-plots",
               "--quiet", "--jobs", "1", "--skin-thickness-um", "0.2"])
    assert rc == 0, capsys.readouterr().err
    res = analyse_stack_file(stack_file, R, SKIN)
    np.testing.assert_allclose(res.table.fold_size_m.to_numpy(), library[SKIN], rtol=1e-9)
    rc = main(["batch", str(stack_file.parent), "--out", str(tmp_path / "c"), "--no-plots",
               "--quiet", "--skin-thickness-um", "3"])
    assert rc == 2 and "--skin-thickness-um" in capsys.readouterr().err


@pytest.mark.parametrize("bad", [-1e-7, 5e-6, math.nan])
def test_stack_options_are_validated(bad):
    with pytest.raises(ValueError, match="skin_thickness_m"):
        StackOptions(bad)
    with pytest.raises(ValueError, match="files"):
        StackOptions(SKIN, files="")


def _pipeline(tmp_path: Path, confocal: str) -> Path:
    p = tmp_path / "p.toml"
    p.write_text(f'[pipeline]\nname = "t"\n\n[confocal]\n{confocal}\n', encoding="utf-8")
    return p


@pytest.mark.parametrize("text, key, needle", [
    ("skin_thickness = 0.2", "skin_thickness", "< 2e-06"),      # µm typed for m
    ("skin_thickness = -1e-7", "skin_thickness", ">= 0"),
    ('skin_thickness = "0.2 um"', "skin_thickness", "must be a number"),
    ("skin = 2e-7", "skin", "skin_thickness"),                 # the nearest valid key
    ('skin_thickness = 2e-7\nfiles = ""', "files", "glob")])
def test_pipeline_confocal_table_is_checked(tmp_path, text, key, needle):
    with pytest.raises(SceneError) as exc:
        load_pipeline(_pipeline(tmp_path, text))
    msg = str(exc.value)
    assert "p.toml" in msg and "confocal" in msg and key in msg and needle in msg


def test_pipeline_confocal_table_typed(tmp_path):
    pl = load_pipeline(_pipeline(tmp_path, 'skin_thickness = 2e-7\nfiles = "*_confocal.*"'))
    assert pl.confocal == StackOptions(2e-7, "*_confocal.*")
    assert pl.confocal.skin_for(tmp_path / "a" / "x_confocal.tif", tmp_path) == 2e-7
    assert pl.confocal.skin_for(tmp_path / "confocal_folding.tif", tmp_path) is None
    assert load_pipeline(_pipeline(tmp_path, "")).confocal == StackOptions()


def test_main_job_states_the_virtual_microscopes_skin():
    """pipelines/sample.toml gives the virtual lab's stacks the skin its microscope states
    (virtual.json, the lab's instrument settings: not a fold size), and none to the
    synthetic renderer's stacks."""
    pl = load_pipeline(REPO / "pipelines" / "sample.toml")
    stated = json.loads((REPO / "sample_data" / "virtual.json").read_text())
    skin = stated["microscope"]["skin_thickness_m"]
    data = REPO / "sample_data"
    for name in ("strong_dR0.2_confocal.tif", "weak_dR0.4_confocal.tif"):
        assert pl.confocal.skin_for(data / name, data) == skin
    for name in ("confocal_folding.tif", "confocal_nonfolding.tif"):
        assert pl.confocal.skin_for(data / name, data) is None
