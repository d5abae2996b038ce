"""Indentation fits against nanite (a peer tool) on the real shared JPK files.

Both fit the same model (Hertz paraboloid, R = 10 µm, ν = 0.5) over the same range (the
whole approach, or nanite's absolute tip-position range) with the same contact-point rule
(free, started at the same value: the last baseline-band point before the contact), on
the same axis (tip position from the measured force, raw force with a free offset, no
contact-point weighting).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import afmconfocal
from afmconfocal.indentation import (
    IndentationOptions,
    approach_arrays,
    band_contact_points,
    fit_indentation,
)

nanite = pytest.importorskip("nanite", reason="nanite (test extra) is not installed")

R = 10e-6
FILES = [
    "fmt-jpk-fd_spot3-0192.jpk-force",
    "fmt-jpk-fd_flipsign_2015.05.22-15.31.49.352.jpk-force",
    "force-save-example.jpk-force",
    "fmt-jpk-fd_map2x2_extracted.jpk-force-map",
    "fmt-jpk-fd_map-data-reference-points.jpk-force-map",
    "fmt-jpk-fd_2020.02.07-16.29.05.036.jpk-qi-data",
]


def _options(cp0: float, tip_range=None) -> IndentationOptions:
    return IndentationOptions(radius_m=R, tip="measured", baseline="none",
                              initial_contact_point_m=cp0, tip_range_m=tip_range)


def _band_contact(curve) -> float:
    h, f, k, _ = approach_arrays(curve)
    return float(band_contact_points([h], [f], k)[0])


def _nanite_fit(apret, cp0: float, range_x=(0, 0)):
    apret.apply_preprocessing(["compute_tip_position"])
    params = nanite.model.model_hertz_paraboloidal.get_parameter_defaults()
    params["R"].set(R)
    params["baseline"].vary = True
    params["contact_point"].set(cp0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        apret.fit_model(model_key="hertz_para", params_initial=params, range_x=range_x,
                        range_type="absolute", x_axis="tip position", y_axis="force",
                        segment="approach", weight_cp=False)
    return apret.fit_properties["params_fitted"]


def test_against_nanite_on_real_files(jpk_dir):
    compared = []
    for name in FILES:
        group = nanite.load_group(jpk_dir / name)
        with afmconfocal.load(jpk_dir / name) as curves:
            assert len(group) == len(curves), name
            for i in range(len(curves)):
                cp0 = _band_contact(curves[i])
                ours = fit_indentation(curves[i], _options(cp0))
                theirs = _nanite_fit(group[i], cp0)
                compared.append((name, i, ours.E_Pa / theirs["E"].value - 1,
                                 ours.contact_point_m - theirs["contact_point"].value))
    assert len(compared) == 14  # 3 single curves, 4 + 3 map curves, 4 QI curves
    for name, i, dE, dcp in compared:
        assert abs(dE) < 0.02, (name, i, dE)
        assert abs(dcp) < 20e-9, (name, i, dcp)


def test_nanite_asserted_values_on_spot3(jpk_dir, jpk_truth):
    """nanite's own test values (full approach and the 17–19 µm range, initial CP 18 µm)."""
    truth = jpk_truth["fmt-jpk-fd_spot3-0192.jpk-force"]["asserted_by_upstream_tests"]
    full = truth["nanite hertz_para fit (R=10 um, nu=0.5, tip position, baseline free, "
                 "initial CP 1.8e-5 m, full approach)"]
    part = truth["nanite hertz_para fit, range 17-19 um"]
    with afmconfocal.load(jpk_dir / "fmt-jpk-fd_spot3-0192.jpk-force") as curves:
        a = fit_indentation(curves[0], _options(1.8e-5))
        b = fit_indentation(curves[0], _options(1.8e-5, (17e-6, 19e-6)))
    assert a.E_Pa == pytest.approx(full["E (Pa)"], abs=full["E tolerance (Pa)"])
    assert a.contact_point_m == pytest.approx(full["contact point (m)"], abs=1e-9)
    assert b.E_Pa == pytest.approx(part["E (Pa)"], rel=0.001)
    assert b.contact_point_m == pytest.approx(part["contact point (m)"], abs=5e-9)


def test_where_nanite_stops_early_our_fit_is_the_better_minimum(jpk_dir):
    """The stiff-lever QI series (k = 35 N/m): nanite's contact point ends below every data
    point (the model there is a constant), ours in the data with a far smaller residual."""
    name = "fmt-jpk-fd_qi-data-2021.04.13.jpk-qi-series"
    group = nanite.load_group(jpk_dir / name)
    with afmconfocal.load(jpk_dir / name) as curves:
        cp0 = _band_contact(curves[0])
        ours = fit_indentation(curves[0], _options(cp0))
    theirs = _nanite_fit(group[0], cp0)
    seg = group[0]["segment"] == 0
    z, f = group[0]["tip position"][seg], group[0]["force"][seg]

    def ssr(E, cp, b):
        d = np.maximum(cp - z, 0.0)
        return float(np.sum((f - b - 4 / 3 * E / 0.75 * np.sqrt(R) * d**1.5) ** 2))

    mine = ssr(ours.E_Pa, ours.contact_point_m, ours.offset_N)
    other = ssr(theirs["E"].value, theirs["contact_point"].value, theirs["baseline"].value)
    assert z.min() < ours.contact_point_m < z.max()
    assert mine < 0.01 * other
