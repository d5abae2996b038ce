"""Readers for rheology tables: G'(ω), G''(ω) sweeps and G(t) relaxation data.

One entry point, :func:`read_rheology`, reads delimited text (comma, tab,
semicolon or whitespace; decimal commas with semicolons), skips instrument
preambles (anything before the first block of numeric rows), and recognises
the column names and units of common exports:

* ``omega_rad_s, Gp_kPa, Gpp_kPa`` (units inside the names);
* a names row followed by a units row (pyvisco master curves ``f, E_stor, E_loss`` /
  ``Hz, MPa, MPa``; TA TRIOS and Anton Paar exports with ``[rad/s]``, ``[Pa]``);
* headerless ``ω  G'  G''`` (pyReSpect ``Gst.dat``: rad/s and Pa assumed) and
  ``t  G`` (s and Pa assumed).

Explicit ``modulus_unit``, ``frequency_unit`` and ``time_unit`` override what
the header says. Everything returned is SI (Pa, s, rad/s). Bad tables raise
:class:`RheologyTableError` naming the file and the line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from afmconfocal.io import limits

__all__ = [
    "FrequencySweep",
    "RelaxationData",
    "RheologyTableError",
    "read_rheology",
    "read_pyvisco_master",
    "MODULUS_UNITS",
    "FREQUENCY_UNITS",
    "TIME_UNITS",
]

FloatArray = NDArray[np.float64]

#: Modulus units and their factor to Pa.
MODULUS_UNITS = {"pa": 1.0, "kpa": 1e3, "mpa": 1e6, "gpa": 1e9}
#: Frequency units and their factor to rad/s.
FREQUENCY_UNITS = {"rad/s": 1.0, "rad_s": 1.0, "1/s": 1.0, "hz": 2.0 * np.pi}
#: Time units and their factor to s.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0}


class RheologyTableError(ValueError):
    """A rheology table that cannot be read; the message names the file and line."""


@dataclass(frozen=True)
class FrequencySweep:
    """G'(ω), G''(ω) in SI units, sorted by ω.

    ``modulus`` is ``"G"`` (shear) or ``"E"`` (tensile); the fit is the same.
    ``sigma_*`` are per-point standard deviations when the table has them.
    """

    omega_rad_s: FloatArray
    G_storage_Pa: FloatArray
    G_loss_Pa: FloatArray
    sigma_storage_Pa: FloatArray | None = None
    sigma_loss_Pa: FloatArray | None = None
    modulus: str = "G"
    source: str = ""
    units: tuple[tuple[str, str], ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        """Number of frequencies."""
        return int(self.omega_rad_s.size)


@dataclass(frozen=True)
class RelaxationData:
    """Relaxation modulus G(t) in SI units, sorted by t."""

    t_s: FloatArray
    G_Pa: FloatArray
    sigma_Pa: FloatArray | None = None
    modulus: str = "G"
    source: str = ""
    units: tuple[tuple[str, str], ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        """Number of times."""
        return int(self.t_s.size)


_NUM = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_UNIT_TOKENS = {**{k: k for k in MODULUS_UNITS}, "rad/s": "rad/s", "rad_s": "rad/s",
                "1/s": "1/s", "hz": "hz", "s": "s", "ms": "ms", "min": "min", "-": "-", "": ""}


def _split(line: str, delim: str | None) -> list[str]:
    parts = line.split(delim) if delim else line.split()
    return [p.strip().strip('"').strip() for p in parts]


def _is_num(s: str) -> bool:
    return bool(_NUM.match(s)) or s.lower() in {"nan", "inf", "-inf"}


def _delimiter(lines: list[str]) -> str | None:
    sample = [ln for ln in lines if ln.strip()][-20:]
    for d in ("\t", ";", ","):
        if sample and all(d in ln for ln in sample):
            return d
    return None


def _unit_of(token: str) -> str | None:
    t = token.strip().strip("[]()").strip().lower().replace(" ", "")
    return _UNIT_TOKENS.get(t)


#: Words a column name may end in that are not units (``storage_modulus``, ``G_prime``).
_NOT_UNITS = {"storage", "loss", "modulus", "mod", "prime", "dprime", "stor", "omega", "freq",
              "frequency", "time", "t", "g", "gp", "gpp", "e", "ep", "epp", "g'", "g''", "relax",
              "relaxation", "sigma", "std", "err", "error", "sd", "uncert", "mean", "avg",
              "value", "data", "measured", "exp", "w", "f", "angular", "ang", "shear", "tensile",
              "1", "2", "gt", "g(t)", "e(t)"}


def _name_unit(name: str) -> str | None:
    """Unit written inside a column name: ``Gp_kPa``, ``G' (Pa)``, ``omega [rad/s]``.

    A unit the parser does not know (``Gp_psi``, ``omega [furlongs]``) comes back as
    ``"?<unit>"``: the column cannot be read without ``--*-unit``, never read as SI.
    """
    low = name.lower().strip()
    m = re.search(r"[\[(]([^\])]*)[\])]", low)
    if m and m.group(1).strip() not in ("t", "") and not re.fullmatch(r"\d+", m.group(1)):
        return _unit_of(m.group(1)) or f"?{m.group(1).strip()}"
    if low.endswith("rad_s") or low.endswith("rad/s"):
        return "rad/s"
    toks = [t for t in re.split(r"[_\s]+", low) if t]
    for tok in reversed(toks):
        u = _unit_of(tok)
        if u:
            return u
    if len(toks) >= 2 and toks[-1] not in _NOT_UNITS and re.fullmatch(r"[a-z/°µ]+", toks[-1]):
        return f"?{toks[-1]}"
    return None


_ROLES = {
    "sigma_storage": r"(sigma|std|err|uncert|sd).*(stor|gp(?!p)|g'(?!')|g1|e_?stor)"
    r"|(stor|gp(?!p)|g1).*(sigma|std|err|uncert)",
    "sigma_loss": r"(sigma|std|err|uncert|sd).*(loss|gpp|g''|g2|e_?loss)"
    r"|(loss|gpp|g2).*(sigma|std|err|uncert)",
    "omega": r"^(omega|w\b|ang)",
    "freq": r"^(f|freq|frequency)\b|^f_|^freq",
    "time": r"^(t|time)\b|^t_|^time",
    "storage": r"stor|^[ge]p(_|$|\s|\[|\()|^[ge]'(?!')|^[ge]1\b|^[ge]_?prime",
    "loss": r"loss|^[ge]pp(_|$|\s|\[|\()|^[ge]''|^[ge]2\b|^[ge]_?dprime",
    "relax": r"relax|^[ge]\(t\)|^[ge]t\b|^[ge](_|$|\s|\[|\()",
}
_SKIP = re.compile(r"true|fit|model|tan|phase|delta|point|visc|eta|temp|strain|stress|torque")


def _roles(names: list[str]) -> dict[str, int]:
    found: dict[str, int] = {}
    for role in _ROLES:
        for j, name in enumerate(names):
            low = name.lower().strip()
            if j in found.values():
                continue
            if role not in ("sigma_storage", "sigma_loss") and (
                _SKIP.search(low) or re.search(r"sigma|std|err|uncert", low)
            ):
                continue
            if re.search(_ROLES[role], low):
                found[role] = j
                break
    return found


def _scale(unit: str | None, table: dict[str, float], what: str, path: str) -> float:
    if unit is None:
        raise RheologyTableError(f"{path}: unknown {what} unit")
    try:
        return table[unit.lower().replace(" ", "")]
    except KeyError:
        raise RheologyTableError(
            f"{path}: unsupported {what} unit {unit!r} (known: {', '.join(table)})"
        ) from None


def read_rheology(
    path: str | Path,
    *,
    modulus_unit: str | None = None,
    frequency_unit: str | None = None,
    time_unit: str | None = None,
) -> FrequencySweep | RelaxationData:
    """Read a G'(ω), G''(ω) or G(t) table into SI units.

    Parameters
    ----------
    path : str or Path
        Delimited text file.
    modulus_unit : {"Pa", "kPa", "MPa", "GPa"}, optional
        Override the modulus unit of every modulus column.
    frequency_unit : {"rad/s", "Hz"}, optional
        Override the frequency unit.
    time_unit : {"s", "ms", "min"}, optional
        Override the time unit (relaxation data).

    Returns
    -------
    FrequencySweep or RelaxationData

    Raises
    ------
    RheologyTableError
        Missing columns, non-numeric or NaN cells, non-positive frequencies or
        times, non-positive G' or G(t); the message names the file and line.
    """
    path = Path(path)
    src = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise RheologyTableError(f"{src}: cannot read ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    lines = text.splitlines()
    delim = _delimiter(lines)
    decimal_comma = delim == ";" and any(re.search(r"\d,\d", ln) for ln in lines[-5:])
    rows: list[list[str]] = []
    for ln in lines:
        cells = _split(ln, delim) if ln.strip() and not ln.lstrip().startswith("#") else []
        if decimal_comma:
            cells = [c.replace(",", ".") for c in cells]
        rows.append(cells)

    def numeric(i: int) -> bool:  # a data row (NaN / inf cells are data, refused later)
        r = rows[i]
        return len(r) >= 2 and all(_is_num(c) for c in r) and any(_NUM.match(c) for c in r)

    start = next(
        (i for i in range(len(rows)) if numeric(i)
         and all(all(_is_num(c) for c in rows[j]) for j in range(i + 1, min(i + 2, len(rows))))),
        None,
    )
    if start is None:
        raise RheologyTableError(f"{src}: no block of numeric rows found")
    ncol = len(rows[start])
    head = [i for i in range(start) if rows[i] and len(rows[i]) >= ncol - 1]
    names: list[str] = []
    units: list[str | None] = [None] * ncol
    if head:
        last = rows[head[-1]][:ncol]
        known = [_unit_of(c) is not None for c in last]
        if len(head) >= 2 and (all(known) or (any(known) and not _roles(last))):
            # a units row; a unit it does not know is kept as "?unit" (refused if used)
            units = [_unit_of(c) or (f"?{c}" if c else None) for c in last] \
                + [None] * (ncol - len(last))
            names = rows[head[-2]][:ncol]
        else:
            names = last
    notes: list[str] = []
    if not names:
        if ncol == 2:
            names = ["t", "G"]
        else:
            names = ["omega", "Gp", "Gpp"] + [f"col{j}" for j in range(3, ncol)]
        notes.append(f"no header: columns read as {', '.join(names[:3])}")
    names = names + [f"col{j}" for j in range(len(names), ncol)]
    units = [u or _name_unit(n) for u, n in zip(units, names, strict=True)]

    n_rows = sum(1 for r in rows[start:] if r)
    if n_rows > limits.cap("table_rows"):
        raise RheologyTableError(f"{src}: {n_rows:,} data rows " + limits.hint("table_rows"))
    data = np.full((len(rows) - start, ncol), np.nan)
    line_no = np.arange(start, len(rows)) + 1
    keep = np.zeros(len(rows) - start, dtype=bool)
    for k, i in enumerate(range(start, len(rows))):
        r = rows[i]
        if not r:
            continue
        if len(r) < ncol:
            raise RheologyTableError(f"{src}, line {i + 1}: {len(r)} columns, expected {ncol}")
        for j, c in enumerate(r[:ncol]):
            if not _is_num(c):
                raise RheologyTableError(
                    f"{src}, line {i + 1}: non-numeric value {c!r} in column {names[j]!r}"
                )
            data[k, j] = float(c)
        keep[k] = True
    data, line_no = data[keep], line_no[keep]
    role = _roles(names)
    mod_col = role.get("storage", role.get("relax"))
    modulus = "E" if mod_col is not None and names[mod_col].strip().lower()[:1] == "e" else "G"

    def column(key: str, what: str, table: dict[str, float], override: str | None) -> FloatArray:
        j = role[key]
        col = data[:, j]
        bad = ~np.isfinite(col)
        if bad.any():
            raise RheologyTableError(
                f"{src}, line {line_no[bad][0]}: NaN or infinite value in column {names[j]!r}"
            )
        unit = override or units[j]
        if unit is not None and unit.startswith("?"):
            raise RheologyTableError(
                f"{src}: column {names[j]!r}: unknown {what} unit {unit[1:]!r} (known: "
                f"{', '.join(table)}); convert the column or give the unit "
                f"(--{'modulus' if what == 'modulus' else what}-unit)")
        if unit is None and what == "modulus":
            notes.append(f"column {names[j]!r}: no unit given, assumed Pa")
            unit = "pa"
        return col * _scale(unit, table, what, src)

    def positive(col: FloatArray, key: str, what: str) -> None:
        bad = col <= 0
        if bad.any():
            raise RheologyTableError(
                f"{src}, line {line_no[bad][0]}: {what} must be positive "
                f"(column {names[role[key]]!r})"
            )

    def spread(col: FloatArray, key: str, what: str) -> None:
        if col.size >= 2 and np.unique(col).size < 2:  # one point: the fit says so
            raise RheologyTableError(
                f"{src}: every {what} in column {names[role[key]]!r} is {col[0]:g}: a fit "
                "needs at least two distinct values")

    unit_pairs = tuple((names[j], units[j] or "") for j in range(ncol))
    if "storage" in role or "loss" in role:
        for key, what in (("storage", "storage modulus"), ("loss", "loss modulus")):
            if key not in role:
                raise RheologyTableError(f"{src}: no {what} column among {names}")
        if "omega" in role:
            w = column("omega", "frequency", FREQUENCY_UNITS, frequency_unit or units[role["omega"]]
                       or "rad/s")
            fkey = "omega"
        elif "freq" in role:
            w = column("freq", "frequency", FREQUENCY_UNITS, frequency_unit or units[role["freq"]]
                       or "hz")
            fkey = "freq"
        else:
            raise RheologyTableError(f"{src}: no frequency column among {names}")
        positive(w, fkey, "frequency")
        spread(w, fkey, "frequency")
        gp = column("storage", "modulus", MODULUS_UNITS, modulus_unit)
        positive(gp, "storage", "storage modulus G'")
        gpp = column("loss", "modulus", MODULUS_UNITS, modulus_unit)
        sp = column("sigma_storage", "modulus", MODULUS_UNITS, modulus_unit) \
            if "sigma_storage" in role else None
        sl = column("sigma_loss", "modulus", MODULUS_UNITS, modulus_unit) \
            if "sigma_loss" in role else None
        o = np.argsort(w, kind="stable")
        return FrequencySweep(
            w[o], gp[o], gpp[o], None if sp is None else sp[o], None if sl is None else sl[o],
            modulus=modulus, source=src, units=unit_pairs, notes=tuple(notes),
        )
    if "time" in role and "relax" in role:
        t = column("time", "time", TIME_UNITS, time_unit or units[role["time"]] or "s")
        positive(t, "time", "time")
        spread(t, "time", "time")
        g = column("relax", "modulus", MODULUS_UNITS, modulus_unit)
        positive(g, "relax", "relaxation modulus G(t)")
        o = np.argsort(t, kind="stable")
        return RelaxationData(t[o], g[o], modulus=modulus, source=src, units=unit_pairs,
                              notes=tuple(notes))
    raise RheologyTableError(
        f"{src}: cannot identify frequency/storage/loss or time/modulus columns among {names}"
    )


def read_pyvisco_master(path: str | Path) -> FrequencySweep:
    """Read a pyvisco frequency-domain master curve (``f, E_stor, E_loss`` / ``Hz, MPa, MPa``)."""
    data = read_rheology(path)
    if not isinstance(data, FrequencySweep):
        raise RheologyTableError(f"{path}: not a frequency-domain master curve")
    return data
