"""TOML text of plain test scenes and pipelines (tables of scalars, lists and inline tables,
and arrays of tables such as ``[[sweep]]``), including the non-finite floats the validation
tests feed in (``nan``, ``inf``)."""

from __future__ import annotations

import math


def toml_value(v) -> str:
    """One TOML value."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else
                                             "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    return repr(v)


def toml_text(d: dict) -> str:
    """A document of tables; a list of tables becomes an array of tables (``[[name]]``)."""
    out = []
    for name, table in d.items():
        for t in table if isinstance(table, list) else [table]:
            out.append(f"[[{name}]]" if isinstance(table, list) else f"[{name}]")
            out += [f"{k} = {toml_value(v)}" for k, v in t.items()]
    return "\n".join(out) + "\n"
