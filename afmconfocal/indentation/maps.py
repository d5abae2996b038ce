"""Modulus and contact-point maps of a force map or QI file (SI units).

The grid comes from the curves' metadata: ``grid_index`` (column, row) and
``grid_shape`` (columns, rows) as the loaders report them (serpentine order already
resolved), ``grid_size`` (width, height, m) for the axes. Grid points without a fit are NaN.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.indentation.fit import IndentationFit
from afmconfocal.io.records import CurveMetadata
from afmconfocal.util.atomic import write_text

__all__ = ["ModulusMap", "modulus_map", "write_map"]


@dataclass(frozen=True)
class ModulusMap:
    """Results arranged on the map grid (row-major: ``[row, column]``).

    Attributes
    ----------
    E_Pa, E_err_Pa : array
        Young's modulus and its standard error, Pa.
    contact_point_m : array
        Contact point (tip position of the surface), m: the height map of the sample.
    x_m, y_m : array
        Column and row centre coordinates relative to the grid corner, m.
    pixel_m : tuple of float
        (width, height) of one grid cell, m.
    model : str
        Model key of the fits.
    """

    E_Pa: np.ndarray
    E_err_Pa: np.ndarray
    contact_point_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    pixel_m: tuple[float, float]
    model: str

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) of the grid, m (for ``imshow``)."""
        w, h = self.pixel_m
        return (0.0, w * self.x_m.size, 0.0, h * self.y_m.size)

    def median_E_Pa(self) -> float:
        """Median modulus over the fitted points, Pa."""
        v = self.E_Pa[np.isfinite(self.E_Pa)]
        return float(np.median(v)) if v.size else float("nan")


def modulus_map(metadata: Sequence[CurveMetadata], fits: Sequence[IndentationFit | None]
                ) -> ModulusMap:
    """Arrange per-curve fits on the map grid.

    Parameters
    ----------
    metadata : sequence of CurveMetadata
        The curves' metadata (``grid_index``, ``grid_shape``, ``grid_size``).
    fits : sequence of IndentationFit or None
        The fit of each curve (None: not fitted).

    Raises
    ------
    ValueError
        Lengths differ, or the curves carry no grid index / grid shape.
    """
    if len(metadata) != len(fits):
        raise ValueError(f"{len(metadata)} curves but {len(fits)} fits")
    shapes = {m.grid_shape for m in metadata if m.grid_shape is not None}
    if not shapes or any(m.grid_index is None for m in metadata):
        path = metadata[0].path if metadata else "?"
        raise ValueError(f"{path}: curves carry no grid index / grid shape; not a map")
    cols, rows = max(shapes)
    E = np.full((rows, cols), np.nan)
    Ee = np.full((rows, cols), np.nan)
    cp = np.full((rows, cols), np.nan)
    model = ""
    for m, r in zip(metadata, fits, strict=True):
        if r is None:
            continue
        c, rw = m.grid_index  # type: ignore[misc]
        model = r.model
        if r.ok:
            E[rw, c], Ee[rw, c] = r.E_Pa, r.E_err_Pa
        cp[rw, c] = r.contact_point_m
    size = next((m.grid_size for m in metadata if m.grid_size is not None), None)
    pw, ph = (size[0] / cols, size[1] / rows) if size else (1.0, 1.0)
    return ModulusMap(E, Ee, cp, (np.arange(cols) + 0.5) * pw, (np.arange(rows) + 0.5) * ph,
                      (float(pw), float(ph)), model)


def write_map(metadata: Sequence[CurveMetadata], fits: Sequence[IndentationFit],
              curves: Sequence[int], stem: Path, *, title: str = "", plot: bool = True
              ) -> list[Path]:
    """Write ``<stem>.modulus.csv`` (one row per fitted curve) and ``<stem>.modulus.png``.

    Nothing is written when the curves carry no grid (a QI series, loose curves).

    Parameters
    ----------
    metadata, fits : sequence
        The fitted curves' metadata and fits.
    curves : sequence of int
        The curves' indices in their file.
    stem : Path
        Output path without the ``.modulus.*`` suffix.
    title : str
        Figure title.
    plot : bool
        Also draw the PNG.

    Returns
    -------
    list of Path
        The files written.
    """
    try:
        mm = modulus_map(metadata, fits)
    except ValueError:
        return []
    rows = []
    for i, m, r in zip(curves, metadata, fits, strict=True):
        gx, gy = m.grid_index  # type: ignore[misc]
        row = r.as_row()
        rows.append({"curve": i, "grid_x": gx, "grid_y": gy, "x_m": mm.x_m[gx],
                     "y_m": mm.y_m[gy],
                     **{k: row[k] for k in ("E_Pa", "E_err_Pa", "contact_point_m",
                                            "indentation_max_m", "fit_rms_N", "flags")}})
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = [write_text(stem.with_name(stem.name + ".modulus.csv"),
                      pd.DataFrame(rows).to_csv(index=False))]
    if plot:
        from afmconfocal.indentation.plot import plot_modulus_map

        out.append(plot_modulus_map(mm, stem.with_name(stem.name + ".modulus.png"),
                                    title=title))
    return out
