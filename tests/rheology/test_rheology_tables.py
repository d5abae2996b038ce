"""Readers: headers, units, preambles, overrides and clear errors for bad tables."""

from __future__ import annotations

import numpy as np
import pytest

from afmconfocal.rheology import FrequencySweep, RelaxationData, RheologyTableError, read_rheology


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_units_in_column_names(sylgard_csv):
    d = read_rheology(sylgard_csv)
    assert isinstance(d, FrequencySweep) and d.n == 30
    assert d.omega_rad_s[0] == pytest.approx(0.01)
    # first row: 2.06357509 kPa, 0.112266826 kPa -> Pa; the *_true_* columns are not used
    assert d.G_storage_Pa[0] == pytest.approx(2063.57509)
    assert d.G_loss_Pa[0] == pytest.approx(112.266826)


def test_pyvisco_master_layout(pyvisco_master_csv):
    d = read_rheology(pyvisco_master_csv)
    assert d.n == 206 and d.modulus == "E"
    assert d.omega_rad_s[0] == pytest.approx(2 * np.pi * 1e-12)  # Hz -> rad/s
    assert d.omega_rad_s[-1] == pytest.approx(2 * np.pi * 1e14)
    assert d.G_storage_Pa[0] == pytest.approx(88.79651575665739e6)  # MPa -> Pa


def test_instrument_preamble_units_row_tsv(tmp_path):
    text = ("Project:\tPDMS\nTest:\tfrequency sweep\n\n"
            "Angular Frequency\tStorage Modulus\tLoss Modulus\tTan(delta)\n"
            "[rad/s]\t[kPa]\t[kPa]\t[-]\n"
            "0.1\t2.0\t0.2\t0.1\n1\t3.0\t0.6\t0.2\n10\t5.0\t2.0\t0.4\n")
    d = read_rheology(write(tmp_path, "trios.txt", text))
    np.testing.assert_allclose(d.omega_rad_s, [0.1, 1, 10])
    np.testing.assert_allclose(d.G_storage_Pa, [2000, 3000, 5000])
    np.testing.assert_allclose(d.G_loss_Pa, [200, 600, 2000])


def test_semicolon_decimal_comma_and_hz(tmp_path):
    text = "Frequency;G';G''\nHz;Pa;Pa\n0,1;100,5;10,25\n1;200;40\n10;300;90\n"
    d = read_rheology(write(tmp_path, "ap.csv", text))
    np.testing.assert_allclose(d.omega_rad_s, 2 * np.pi * np.array([0.1, 1, 10]))
    np.testing.assert_allclose(d.G_storage_Pa, [100.5, 200, 300])


def test_explicit_overrides(tmp_path):
    text = "omega,Gp,Gpp\n1,2,0.5\n2,3,0.7\n4,4,0.9\n"
    p = write(tmp_path, "plain.csv", text)
    d = read_rheology(p)
    assert any("assumed Pa" in n for n in d.notes)
    np.testing.assert_allclose(d.G_storage_Pa, [2, 3, 4])
    d2 = read_rheology(p, modulus_unit="kPa", frequency_unit="Hz")
    np.testing.assert_allclose(d2.G_storage_Pa, [2000, 3000, 4000])
    np.testing.assert_allclose(d2.omega_rad_s, 2 * np.pi * np.array([1, 2, 4]))


def test_headerless_and_sorting(tmp_path):
    d = read_rheology(write(tmp_path, "Gst.dat", "10 5 2\n1 3 0.6\n0.1 2 0.2\n"))
    np.testing.assert_allclose(d.omega_rad_s, [0.1, 1, 10])
    np.testing.assert_allclose(d.G_loss_Pa, [0.2, 0.6, 2])


def test_relaxation_table(tmp_path):
    d = read_rheology(write(tmp_path, "relax.csv", "t_ms,G_kPa\n1,10\n10,8\n100,5\n"))
    assert isinstance(d, RelaxationData)
    np.testing.assert_allclose(d.t_s, [1e-3, 1e-2, 0.1])
    np.testing.assert_allclose(d.G_Pa, [1e4, 8e3, 5e3])


def test_pyvisco_time_domain_layout(tmp_path):
    text = "t, E_relax\ns, MPa\n0.01, 10\n0.1, 8\n1, 5\n"
    d = read_rheology(write(tmp_path, "pv_time.csv", text))
    assert isinstance(d, RelaxationData) and d.modulus == "E"
    np.testing.assert_allclose(d.G_Pa, [1e7, 8e6, 5e6])


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("omega_rad_s,Gp_Pa\n1,2\n2,3\n3,4\n", "loss modulus"),
        ("omega_rad_s,Gp_Pa,Gpp_Pa\n1,2,1\n-2,3,1\n3,4,1\n", "line 3: frequency must be positive"),
        ("omega_rad_s,Gp_Pa,Gpp_Pa\n1,2,1\n2,3,1\n3,nan,1\n4,5,1\n", "line 4: NaN"),
        ("omega_rad_s,Gp_Pa,Gpp_Pa\n1,2,1\n2,3,1\n3,x,1\n", "line 4: non-numeric"),
        ("omega_rad_s,Gp_Pa,Gpp_Pa\n1,2,1\n2,3,1\n3,4\n", "line 4: 2 columns"),
        ("omega_rad_s,Gp_furlong,Gpp_furlong\n1,2,1\n2,3,1\n3,4,1\n",
         "column 'Gp_furlong': unknown modulus unit 'furlong'"),  # never read as Pa
        ("just some words\nand more\n", "no block of numeric rows"),
    ],
)
def test_bad_tables_name_file_and_row(tmp_path, text, needle):
    p = write(tmp_path, "bad.csv", text)
    with pytest.raises(RheologyTableError) as info:
        read_rheology(p)
    assert str(p) in str(info.value)
    assert needle in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(RheologyTableError, match="cannot read"):
        read_rheology(tmp_path / "nope.csv")
