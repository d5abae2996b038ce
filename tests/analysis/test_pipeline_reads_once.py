"""A pipeline reads each instrument file once, analyses each stack once, and a rerun with
nothing new reads and analyses nothing (results cached by file content)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pandas as pd
import pytest

import afmconfocal.confocal.pipeline as confocal_pipeline
import afmconfocal.rheology.workflow as rheology_workflow
from afmconfocal.io.registry import FormatSpec, find_instrument_files
from afmconfocal.workflow.pipeline import run_pipeline

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"


@pytest.fixture()
def counted(monkeypatch):
    """Count every loader call (by file), every stack analysis and every Prony fit."""
    calls: dict[str, Counter] = {"load": Counter(), "stack": Counter(), "prony": Counter()}
    reader = FormatSpec.reader

    def counting_reader(self):
        func = reader(self)

        def wrapped(path, *args, **kwargs):
            calls["load"][Path(path).name] += 1
            return func(path, *args, **kwargs)
        return wrapped

    analyse = confocal_pipeline.analyse_record

    def counting_analyse(stack, *args, **kwargs):
        calls["stack"][Path(stack.path).name] += 1
        return analyse(stack, *args, **kwargs)

    fit = rheology_workflow.fit_prony

    def counting_fit(*args, **kwargs):
        calls["prony"]["fit"] += 1
        return fit(*args, **kwargs)

    monkeypatch.setattr(FormatSpec, "reader", counting_reader)
    monkeypatch.setattr("afmconfocal.confocal.analyse_record", counting_analyse)
    monkeypatch.setattr(rheology_workflow, "fit_prony", counting_fit)
    return calls


def test_each_file_read_once_and_a_rerun_reads_nothing(tmp_path: Path, counted) -> None:
    toml = tmp_path / "p.toml"
    toml.write_text(f'[pipeline]\nname = "once"\ndata = "{SAMPLE}"\n'
                    f'rheology = "{SAMPLE / "rheology_sylgard60.tsv"}"\njobs = 1\n')
    out = tmp_path / "out"
    files = {p.name for p, _ in find_instrument_files(SAMPLE)}
    stacks = {p.name for p, kind in find_instrument_files(SAMPLE) if kind == "stack"}
    assert len(files) == 23 and stacks == {"confocal_folding.tif", "confocal_nonfolding.tif",
                                           *(f"{n}_confocal.tif" for n in (
                                               "strong_dR0.2", "strong_dR0.4", "weak_dR0.2",
                                               "weak_dR0.4"))}

    s1 = run_pipeline(toml, out, progress=False)
    assert s1.files == 23 and s1.failures == 0
    assert counted["load"] == Counter(dict.fromkeys(files, 1))  # one read per file
    assert counted["stack"] == Counter(dict.fromkeys(stacks, 1))  # one analysis per stack
    assert counted["prony"]["fit"] == 1
    first = pd.read_csv(out / "batch" / "curves.csv")
    frames = (out / "confocal" / "confocal_folding" / "frames.csv").read_text()

    for c in counted.values():
        c.clear()
    s2 = run_pipeline(toml, out, progress=False)
    assert s2.files == 23 and s2.failures == 0
    assert sum(counted["load"].values()) == 0 and sum(counted["stack"].values()) == 0
    assert counted["prony"]["fit"] == 0
    pd.testing.assert_frame_equal(pd.read_csv(out / "batch" / "curves.csv"), first)
    assert (out / "confocal" / "confocal_folding" / "frames.csv").read_text() == frames
    assert (out / "report" / "index.html").is_file()

    # a changed file is read again, and only that one
    for c in counted.values():
        c.clear()
    data = tmp_path / "data"
    data.mkdir()
    for p in SAMPLE.iterdir():
        (data / p.name).symlink_to(p)
    (data / "probe.json").unlink()
    (data / "probe.json").write_text((SAMPLE / "probe.json").read_text())
    toml.write_text(toml.read_text().replace(f'data = "{SAMPLE}"', f'data = "{data}"'))
    (data / "indentation_hertz.jpk-force").unlink()
    (data / "indentation_hertz.jpk-force").write_bytes(
        (SAMPLE / "indentation_hertz.jpk-force").read_bytes() + b"")
    run_pipeline(toml, out, progress=False)
    assert sum(counted["load"].values()) == 0  # same bytes, same options: still cached
    lateral = data / "strong_dR0.4_lateral.jpk-force"
    lateral.unlink()
    lateral.write_bytes((SAMPLE / "weak_dR0.4_lateral.jpk-force").read_bytes())
    run_pipeline(toml, out, progress=False)
    assert counted["load"] == Counter({lateral.name: 1})
