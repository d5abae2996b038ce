"""``afmconfocal prony fit|show`` and the written files (JSON, CSV, Abaqus, plot), synth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from afmconfocal.cli import main
from afmconfocal.rheology import SYLGARD60
from afmconfocal.rheology.export import SCHEMA, load_material, read_fit_json


def test_fit_json_to_stdout(sylgard_csv, capsys):
    assert main(["prony", "fit", str(sylgard_csv), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    for key in ("G_inf_Pa", "modes", "rms_rel_storage", "rms_rel_loss", "n_modes"):
        assert key in obj
    assert obj["schema"] == SCHEMA and obj["n_modes"] == len(obj["modes"]) == 6
    assert set(obj["modes"][0]) >= {"G_Pa", "tau_s", "g"}
    assert obj["G_inf_Pa"] == pytest.approx(1890, rel=0.03)
    assert obj["provenance"]["sha256"] and obj["units"]["modulus"] == "Pa"
    assert sum(m["g"] for m in obj["modes"]) + obj["G_inf_Pa"] / obj["G0_Pa"] == pytest.approx(1)


def test_fit_writes_all_outputs_and_show_reads_them(sylgard_csv, tmp_path, capsys):
    out, inp, png, csv = (tmp_path / n for n in ("fit.json", "fit.inp", "fit.png", "fit.csv"))
    rc = main(["prony", "fit", str(sylgard_csv), "--modes", "6", "--out", str(out),
               "--abaqus", str(inp), "--plot", str(png), "--csv", str(csv)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "G_inf" in text and "warning: G0" in text
    series = load_material(out)
    assert series.n_modes == 6
    lines = inp.read_text().splitlines()
    i = lines.index("*VISCOELASTIC, TIME=PRONY")
    rows = [list(map(float, ln.split(","))) for ln in lines[i + 1:]]
    np.testing.assert_allclose([r[0] for r in rows], series.g_rel, rtol=1e-7)
    np.testing.assert_allclose([r[2] for r in rows], series.tau_s, rtol=1e-7)
    assert all(r[1] == 0 for r in rows) and sum(r[0] for r in rows) < 1
    assert png.stat().st_size > 10_000
    assert csv.read_text().splitlines()[0] == "mode,tau_s,G_Pa,g"
    png2 = tmp_path / "show.png"
    assert main(["prony", "show", str(out), "--plot", str(png2)]) == 0
    assert "tau_s" in capsys.readouterr().out and png2.is_file()


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (None, "cannot read"),
        ("omega_rad_s,Gp_Pa,Gpp_Pa\n1,2,1\n2,nan,1\n3,4,1\n", "line 3: NaN"),
        ("omega_rad_s,Gp_Pa,Gpp_Pa\n1,2000,300\n", "a Prony fit needs at least 3"),
        ("omega_rad_s,Gp_Pa\n1,2\n2,3\n3,4\n", "no loss modulus column"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, content, needle):
    p = tmp_path / "bad.csv"
    if content is not None:
        p.write_text(content)
    assert main(["prony", "fit", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(p) in err and needle in err


def test_show_rejects_non_fit_json(tmp_path, capsys):
    p = tmp_path / "x.json"
    p.write_text('{"a": 1}')
    assert main(["prony", "show", str(p)]) == 2
    assert "not a Prony fit" in capsys.readouterr().err
    p.write_text("{")
    assert main(["prony", "show", str(p)]) == 2


def test_modes_argument_validation(sylgard_csv):
    with pytest.raises(SystemExit):
        main(["prony", "fit", str(sylgard_csv), "--modes", "many"])


def test_synth_rheology_is_deterministic_with_truth(tmp_path):
    from afmconfocal.synth import generator

    a = generator("rheology")(tmp_path / "a" if (tmp_path / "a").mkdir() is None else None, 0)
    b = generator("rheology")(tmp_path / "b" if (tmp_path / "b").mkdir() is None else None, 0)
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    truth = read_fit_json(a[1])
    assert truth["G_inf_Pa"] == SYLGARD60.G_inf_Pa and len(truth["modes"]) == 6
    floor = truth["noise_floor_rms_rel"]
    assert 0.01 < floor["storage"] < 0.03 and 0.01 < floor["loss"] < 0.03
    assert main(["prony", "fit", str(a[0]), "--json"]) == 0
