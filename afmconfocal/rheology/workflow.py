"""Fit a rheology file and write the fit's outputs: what ``afmconfocal prony fit`` and a
pipeline's Prony step both do, as library functions.

Example::

    from afmconfocal.rheology.workflow import fit_file, write_fit

    fit, obj = fit_file("sample_data/rheology_sylgard60.tsv")
    write_fit(fit, obj, json_path="prony/fit.json", plot="prony/fit.png")
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from afmconfocal.rheology import export
from afmconfocal.rheology.fit import PronyFit, fit_prony
from afmconfocal.rheology.tables import read_rheology
from afmconfocal.util.atomic import write_text

__all__ = ["fit_file", "write_fit"]


def fit_file(path: str | Path, *, modulus_unit: str | None = None,
             frequency_unit: str | None = None, time_unit: str | None = None,
             **fit_options: Any) -> tuple[PronyFit, dict[str, Any]]:
    """Read a rheology table and fit a Prony series to it.

    Parameters
    ----------
    path : str or Path
        CSV/TSV of ω, G′, G″ or t, G(t) (:func:`afmconfocal.rheology.read_rheology`).
    modulus_unit, frequency_unit, time_unit : str, optional
        Units of the table's columns when its header does not say them.
    **fit_options
        Passed to :func:`afmconfocal.rheology.fit_prony` (``modes``, ``criterion``, …).

    Returns
    -------
    fit : PronyFit
    obj : dict
        The result object of the material file (:func:`afmconfocal.rheology.export.fit_to_dict`).

    Raises
    ------
    RheologyTableError, PronyFitError
        A table that cannot be read, or data that cannot be fitted (naming the file).
    """
    data = read_rheology(path, modulus_unit=modulus_unit, frequency_unit=frequency_unit,
                         time_unit=time_unit)
    fit = fit_prony(data, **fit_options)
    return fit, export.fit_to_dict(fit)


def write_fit(fit: PronyFit, obj: dict[str, Any], *, json_path: str | Path | None = None,
              csv: str | Path | None = None, abaqus: str | Path | None = None,
              plot: str | Path | None = None, title: str = "") -> None:
    """Write a fit's outputs (each atomically: a reader sees the old file or the new one).

    Parameters
    ----------
    fit, obj : PronyFit, dict
        From :func:`fit_file`.
    json_path : str or Path, optional
        The result / material JSON (schema ``afmconfocal.prony/1``).
    csv : str or Path, optional
        The mode table.
    abaqus : str or Path, optional
        ``*VISCOELASTIC, TIME=PRONY`` lines.
    plot : str or Path, optional
        A figure of the data, the fit, its band and the residuals.
    title : str
        The figure's title.

    Raises
    ------
    OSError
        A file that cannot be written (``filename`` names it).
    """
    if json_path is not None:
        write_text(json_path, json.dumps(obj, indent=2) + "\n")
    if csv is not None:
        export.write_modes_csv(fit.series, csv)
    if abaqus is not None:
        export.write_abaqus(fit.series, abaqus)
    if plot is not None:
        from afmconfocal.rheology.plot import plot_prony

        Path(plot).parent.mkdir(parents=True, exist_ok=True)
        plot_prony(fit.series, fit.cov_log, obj["data"], plot, title=title)
