"""``afmconfocal info`` on real files: text and the documented JSON."""

from __future__ import annotations

import json

import pytest

from afmconfocal.cli import main


def test_info_json_matches_truth(jpk_dir, jpk_truth, capsys):
    name = "fmt-jpk-fd_spot3-0192.jpk-force"
    assert main(["info", "--json", str(jpk_dir / name)]) == 0
    d = json.loads(capsys.readouterr().out)
    t = jpk_truth[name]
    assert d["file"] == str(jpk_dir / name) and d["n_curves"] == 1
    c = d["curves"][0]
    assert c["spring_constant"] == t["spring_constant_N_per_m"]
    assert c["sensitivity"] == t["sensitivity_m_per_V"]
    seg = c["segments"][0]
    assert seg["kind"] == "extend" and seg["num_points"] == 2000
    fl = t["first_last_per_segment"]["seg0"]
    assert seg["channels"]["vDeflection"]["unit"] == "N"
    assert seg["channels"]["vDeflection"]["first"] == pytest.approx(fl["vDeflection[force]"][0],
                                                                    rel=1e-12)
    assert seg["channels"]["height"]["last"] == pytest.approx(fl["height[default]"][1], rel=1e-12)


def test_info_calibration_flags(jpk_dir, jpk_truth, capsys):
    name = "fmt-jpk-fd_single-modified_2023.jpk-force"
    assert main(["info", str(jpk_dir / name)]) == 0
    out = capsys.readouterr().out
    assert "spring constant missing" in out and "--spring-constant" in out
    assert main(["info", "--json", "--spring-constant", "12", str(jpk_dir / name)]) == 0
    d = json.loads(capsys.readouterr().out)
    ch = d["curves"][0]["segments"][0]["channels"]["vDeflection"]
    assert ch["unit"] == "N"
    assert ch["first"] == pytest.approx(
        jpk_truth[name]["asserted_by_upstream_tests"]["force[0] with spring constant=12 (N)"],
        rel=1e-12)


def test_info_bad_file_goes_on(jpk_dir, tmp_path, capsys):
    bad = tmp_path / "broken.jpk-force"
    bad.write_bytes(b"PK\x03\x04garbage")
    good = jpk_dir / "fmt-jpk-fd_spot3-0192.jpk-force"
    assert main(["info", "--json", str(bad), str(good)]) == 1
    captured = capsys.readouterr()
    assert "broken.jpk-force" in captured.err and "Traceback" not in captured.err
    assert json.loads(captured.out)["n_curves"] == 1
