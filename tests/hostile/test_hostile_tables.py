"""Hostile input, rheology tables and Prony files: unknown units refused naming the
column, all-equal frequencies refused, a NaN names its line, a row cap, and a Prony path
that is not a Prony file named (issue 20)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from afmconfocal.cli import main as cli_main
from afmconfocal.rheology import RheologyTableError, read_rheology

GOOD = "omega_rad_s,Gp_Pa,Gpp_Pa\n1,2000,300\n10,2500,500\n100,3000,800\n"


def _w(tmp_path: Path, text: str, name: str = "t.csv") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


SWEEP = "1,2000,300\n10,2500,500\n100,3000,800\n"
RELAX = "1,2000\n10,1500\n100,1200\n"


@pytest.mark.parametrize("header,body,needle", [
    ("omega_rad_s,Gp_psi,Gpp_psi", SWEEP, "column 'Gp_psi': unknown modulus unit 'psi'"),
    ("omega_furlongs,Gp_Pa,Gpp_Pa", SWEEP,
     "column 'omega_furlongs': unknown frequency unit 'furlongs'"),
    ("omega [rad/s],G' [bar],G'' [bar]", SWEEP, "unknown modulus unit 'bar'"),
    ("t_fortnight,G_Pa", RELAX, "column 't_fortnight': unknown time unit 'fortnight'"),
    ("omega,Gp,Gpp\nrad/s,psi,psi", SWEEP, "column 'Gp': unknown modulus unit 'psi'"),
])
def test_unknown_units_are_refused_naming_the_column(tmp_path, header, body, needle):
    p = _w(tmp_path, header + "\n" + body)
    with pytest.raises(RheologyTableError, match="unknown") as err:
        read_rheology(p)
    assert needle in str(err.value) and str(p) in str(err.value)


def test_an_override_reads_an_unknown_suffix(tmp_path):
    p = _w(tmp_path, GOOD.replace("Gp_Pa,Gpp_Pa", "Gp_psi,Gpp_psi"))
    d = read_rheology(p, modulus_unit="kPa")  # the user says what the column holds
    assert d.G_storage_Pa[0] == pytest.approx(2e6)


def test_known_units_and_descriptive_suffixes_still_read(tmp_path):
    p = _w(tmp_path, "omega_rad_s,storage_modulus,loss_modulus\n1,2,1\n2,3,1\n3,4,1\n")
    d = read_rheology(p)
    assert d.G_storage_Pa[2] == 4.0 and any("assumed Pa" in n for n in d.notes)
    p = _w(tmp_path, "f_Hz,Gp_kPa,Gpp_kPa\n1,2,1\n2,3,1\n3,4,1\n")
    d = read_rheology(p)
    assert d.G_storage_Pa[0] == 2e3 and d.omega_rad_s[0] == pytest.approx(6.283185307)


def test_all_equal_frequencies_are_refused(tmp_path):
    p = _w(tmp_path, "omega_rad_s,Gp_Pa,Gpp_Pa\n5,2000,300\n5,2500,500\n5,3000,800\n")
    with pytest.raises(RheologyTableError, match="every frequency .* is 5.*two distinct"):
        read_rheology(p)


def test_nan_in_the_first_row_names_the_line(tmp_path):
    p = _w(tmp_path, "omega_rad_s,Gp_Pa,Gpp_Pa\nnan,2000,300\n10,2500,500\n100,3000,800\n")
    with pytest.raises(RheologyTableError, match="line 2: NaN"):
        read_rheology(p)


def test_row_cap_refuses_early_and_is_overridable(tmp_path, monkeypatch):
    rows = "\n".join(f"{1 + i * 1e-3},{2000 + i},{300 + i}" for i in range(2000))
    p = _w(tmp_path, "omega_rad_s,Gp_Pa,Gpp_Pa\n" + rows + "\n")
    monkeypatch.setenv("AFMCONFOCAL_MAX_TABLE_ROWS", "1000")
    t0 = time.perf_counter()
    with pytest.raises(RheologyTableError, match="2,000 data rows.*AFMCONFOCAL_MAX_TABLE_ROWS"):
        read_rheology(p)
    assert time.perf_counter() - t0 < 2.0
    monkeypatch.setenv("AFMCONFOCAL_MAX_TABLE_ROWS", "5000")
    assert read_rheology(p).n == 2000


def test_prony_cli_names_column_exit_2(tmp_path, capsys):
    p = _w(tmp_path, GOOD.replace("Gp_Pa", "Gp_psi"))
    assert cli_main(["prony", "fit", str(p)]) == 2
    err = capsys.readouterr().err
    assert "Gp_psi" in err and "Traceback" not in err


@pytest.mark.parametrize("content", ["not json at all", "[1, 2, 3]", '{"schema": 1}',
                                     '{"schema": "afmconfocal.prony/1", "modes": 3}'])
def test_prony_material_that_is_not_one_names_the_file(tmp_path, content):
    from fem.physics.viscoelastic import read_prony

    p = _w(tmp_path, content, "fit.json")
    with pytest.raises(ValueError, match="not an afmconfocal.prony material file|needs") as e:
        read_prony(p)
    assert str(p) in str(e.value) and "Expecting value" not in str(e.value).split(":")[0]


def test_prony_show_on_garbage(tmp_path, capsys):
    p = _w(tmp_path, json.dumps({"hello": 1}), "fit.json")
    assert cli_main(["prony", "show", str(p)]) == 2
    assert str(p) in capsys.readouterr().err
