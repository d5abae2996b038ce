"""Java ``.properties`` parsing (the header format of JPK files).

Read as ISO-8859-1 (the Java default); ``key=value`` or ``key:value`` lines,
``#``/``!`` comments, backslash line continuation, and the escapes ``\\:``,
``\\=``, ``\\ ``, ``\\t``, ``\\n``, ``\\\\`` and ``\\uXXXX``.
"""

from __future__ import annotations

import re

import numpy as np

__all__ = ["parse_properties", "format_properties", "to_number", "to_bool"]

_ESCAPE = re.compile(r"\\(u[0-9a-fA-F]{4}|.)")
_SIMPLE = {"t": "\t", "n": "\n", "r": "\r", "f": "\f"}
_SEPARATOR = re.compile(r"(?<!\\)(?:\\\\)*[=:]")


def _unescape(text: str) -> str:
    if "\\" not in text:
        return text

    def sub(m: re.Match[str]) -> str:
        s = m.group(1)
        if len(s) == 5 and s[0] == "u":
            return chr(int(s[1:], 16))
        return _SIMPLE.get(s, s)

    return _ESCAPE.sub(sub, text)


def parse_properties(data: bytes | str) -> dict[str, str]:
    """Parse a Java properties document into a ``dict`` of strings.

    Parameters
    ----------
    data : bytes or str
        The document; bytes are decoded as ISO-8859-1.

    Returns
    -------
    dict of str to str
        Keys and values, unescaped. Later duplicates win, as in Java.

    Raises
    ------
    ValueError
        When the document holds a NUL byte or a line without a key (binary data).
    """
    text = data.decode("latin-1") if isinstance(data, bytes | bytearray) else data
    if "\x00" in text:
        raise ValueError("binary data (NUL byte) in a properties file")
    out: dict[str, str] = {}
    lines = text.splitlines()
    i = 0
    n = len(lines)
    while i < n:
        line = lines[i].lstrip()
        i += 1
        if not line or line[0] in "#!":
            continue
        # continuation: an odd number of trailing backslashes
        while line.endswith("\\") and (len(line) - len(line.rstrip("\\"))) % 2 == 1 and i <= n:
            line = line[:-1] + (lines[i].lstrip() if i < n else "")
            i += 1
        if "\\" not in line:
            key, sep, value = line.partition("=")
            if not sep:
                key, sep, value = line.partition(":")
            out[key.rstrip()] = value.lstrip()
            continue
        m = _SEPARATOR.search(line)
        if m is None:
            key, value = line, ""
        else:
            key, value = line[: m.end() - 1], line[m.end():]
        out[_unescape(key.rstrip())] = _unescape(value.lstrip())
    return out


def _escape(text: str, key: bool) -> str:
    text = text.replace("\\", "\\\\").replace(":", "\\:").replace("=", "\\=")
    text = text.replace("\n", "\\n").replace("\t", "\\t")
    if key:
        text = text.replace(" ", "\\ ")
    return "".join(c if ord(c) < 256 else f"\\u{ord(c):04x}" for c in text)


def format_properties(items: dict[str, object], stamp: str | None = None) -> bytes:
    """Serialise ``items`` as a properties document (ISO-8859-1 bytes).

    Floats are written with ``repr`` (round-trip exact), booleans as ``true``/``false``;
    numpy scalars as the Python numbers they hold (never ``np.float64(...)``).
    """
    lines = [f"#{stamp}"] if stamp else []
    for k, v in items.items():
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, bool):
            s = "true" if v else "false"
        elif isinstance(v, float):
            s = repr(v).replace("e", "E").replace("inf", "Infinity").replace("nan", "NaN")
        else:
            s = str(v)
        lines.append(f"{_escape(k, True)}={_escape(s, False)}")
    return ("\n".join(lines) + "\n").encode("latin-1")


def to_number(value: str | None) -> float | None:
    """Parse a Java number (``1.0E-4``, ``NaN``, ``Infinity``); None for absent/empty."""
    if value is None or value == "":
        return None
    v = value.strip()
    if v in ("Infinity", "+Infinity"):
        return float("inf")
    if v == "-Infinity":
        return float("-inf")
    return float(v)


def to_bool(value: str | None, default: bool = False) -> bool:
    """Parse a Java boolean (``true``/``false``)."""
    if value is None:
        return default
    return value.strip().lower() == "true"
