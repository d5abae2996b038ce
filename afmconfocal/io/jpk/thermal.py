"""JPK thermal-noise calibration exports (``.tnd``).

UTF-8 text: ``# key: value`` header lines whose values carry SI prefixes and
Unicode (``11.0399 nm/V``, ``45.8785 mN/m``, ``25.0 ℃``, ``4.501×10⁻¹⁰ V²/Hz``),
``# Channels:`` and ``# Units:`` lines, a blank line, then four columns:
frequency (Hz) and the deflection power spectral densities (V²/Hz).
The header is parsed by key, not by a fixed count of lines.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from afmconfocal.io.errors import CorruptFileError, LoaderError

__all__ = ["ThermalNoise", "read_thermal_noise", "parse_quantity"]

_PREFIX = {"y": 1e-24, "z": 1e-21, "a": 1e-18, "f": 1e-15, "p": 1e-12, "n": 1e-9,
           "µ": 1e-6, "μ": 1e-6, "u": 1e-6, "m": 1e-3, "": 1.0, "k": 1e3, "M": 1e6,
           "G": 1e9}
_SUPER = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁺", "0123456789-+")
_NUMBER = re.compile(r"^\s*([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)(?:\s*×\s*10([⁻⁺]?[⁰¹²³⁴⁵⁶⁷⁸⁹]+))?"
                     r"\s*(.*)$")
_BASE_UNITS = ("N/m", "m/V", "Hz", "V/√Hz", "V²/Hz", "m", "Pa·s", "s")


def parse_quantity(text: str) -> tuple[float, str]:
    """Parse ``"11.0399 nm/V"`` → ``(1.10399e-08, "m/V")``, converting SI prefixes.

    Temperatures in ℃ become K. Units that are not recognised are returned as
    written, with the number unscaled.

    Raises
    ------
    ValueError
        When ``text`` does not start with a number.
    """
    m = _NUMBER.match(text)
    if m is None:
        raise ValueError(f"not a quantity: {text!r}")
    value = float(m.group(1))
    if m.group(2):
        value *= 10.0 ** int(m.group(2).translate(_SUPER))
    unit = m.group(3).strip()
    if unit in ("℃", "°C"):
        return value + 273.15, "K"
    for base in _BASE_UNITS:
        if unit.endswith(base) and unit[: -len(base)] in _PREFIX:
            return value * _PREFIX[unit[: -len(base)]], base
    return value, unit


@dataclass(frozen=True)
class ThermalNoise:
    """A thermal-noise calibration: results in SI and the spectrum.

    Attributes
    ----------
    sensitivity : float
        Deflection sensitivity, m/V.
    spring_constant : float
        Spring constant, N/m.
    resonance_frequency : float or None
        Fitted resonance, Hz.
    quality_factor : float or None
        Fitted quality factor.
    temperature : float or None
        Temperature, K.
    frequency : ndarray
        Frequencies, Hz.
    psd : ndarray
        Columns after frequency (deflection PSD, average, fit), V²/Hz.
    columns : tuple of str
        Column names as written.
    header : dict
        Every header value as written.
    """

    sensitivity: float
    spring_constant: float
    resonance_frequency: float | None
    quality_factor: float | None
    temperature: float | None
    frequency: np.ndarray
    psd: np.ndarray
    columns: tuple[str, ...]
    header: dict[str, str] = field(default_factory=dict)


def read_thermal_noise(path: str | Path) -> ThermalNoise:
    """Read a JPK ``.tnd`` thermal-noise export (see the module docstring).

    Raises
    ------
    CorruptFileError
        Missing sensitivity or spring constant, or malformed data rows.
    """
    path = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise LoaderError(f"cannot read as UTF-8 text ({exc})", path=path) from None
    header: dict[str, str] = {}
    rows: list[str] = []
    for line in text.splitlines():
        if line.startswith("#"):
            key, sep, value = line[1:].partition(":")
            if sep:
                header[key.strip()] = value.strip()
        elif line.strip():
            rows.append(line)

    def quantity(key: str, required: bool = False) -> float | None:
        if key not in header:
            if required:
                raise CorruptFileError(f"header has no {key!r}", path=path)
            return None
        try:
            return parse_quantity(header[key])[0]
        except ValueError:
            raise CorruptFileError(f"header {key!r}: cannot parse {header[key]!r}",
                                   path=path) from None

    columns = tuple(re.findall(r"'([^']*)'", header.get("Channels", "")))
    try:
        data = np.array(" ".join(rows).split(), dtype=float)
        data = data.reshape(len(rows), -1)
    except ValueError:
        raise CorruptFileError("data rows are not a rectangular table of numbers",
                               path=path) from None
    return ThermalNoise(
        sensitivity=quantity("sensitivity", True), spring_constant=quantity("spring constant",
                                                                            True),
        resonance_frequency=quantity("parameter.f"), quality_factor=quantity("parameter.Q"),
        temperature=quantity("settings.temperature"), frequency=data[:, 0], psd=data[:, 1:],
        columns=columns, header=header)
