"""``afmconfocal info``: describe force-curve files (segments, channels, calibration).

``--json`` prints one JSON object per file (SI values)::

    {"file": str, "format": str, "n_curves": int,
     "curves": [{"index": int, "index_folder": int|null,
                 "spring_constant": float|null,        # N/m
                 "sensitivity": float|null,            # m/V
                 "calibration_source": {...},
                 "position": [x_m, y_m]|null, "position_index": int|null,
                 "grid_index": [col, row]|null,
                 "segments": [{"kind": str, "num_points": int, "duration": float|null,
                               "channels": {NAME: {"slot": str, "unit": str,
                                                   "first": float, "last": float,
                                                   "n": int}},
                               "missing_channels": [str], "notes": [str]}]}]}
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

from afmconfocal.io import LoaderError, MissingCalibrationError, load
from afmconfocal.io.records import Curve, Segment

__all__ = ["register", "run", "describe"]

TEXT_CURVES = 4


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "info", help="describe force-curve files: segments, points, channels, calibration",
        description="Print the segments, points, channels (with units and first/last values "
        "in SI), calibration and positions of JPK force files (.jpk-force, .jpk-force-map, "
        ".jpk-qi-data, .jpk-qi-series) and JPK text exports.")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object per file (SI units; schema in the README)")
    p.add_argument("--spring-constant", type=float, metavar="K",
                   help="cantilever spring constant in N/m (overrides the file)")
    p.add_argument("--sensitivity", type=float, metavar="S",
                   help="deflection sensitivity in m/V (overrides the file)")
    p.add_argument("--curve", type=int, action="append", metavar="N",
                   help="only curve N of a map (repeatable); default: all (text: first "
                   f"{TEXT_CURVES})")
    p.add_argument("--allow-truncated", action="store_true",
                   help="read data blocks shorter than their header says (with a warning)")
    p.set_defaults(func=run)


def _num(x: float | None) -> float | None:
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else float(x)


def _segment(seg: Segment) -> dict:
    channels: dict[str, dict] = {}
    notes: list[str] = []
    for name in seg.channel_names:
        slot = seg.default_slot(name)
        try:
            arr = seg.channel(name, slot)
        except MissingCalibrationError as exc:
            notes.append(exc.reason)
            slot = seg.slots(name)[0]
            try:
                arr = seg.channel(name, slot)
            except LoaderError as exc2:
                notes.append(exc2.reason)
                continue
        except LoaderError as exc:
            notes.append(f"{name}: {exc.reason}")
            continue
        channels[name] = {"slot": slot, "unit": seg.unit(name, slot),
                          "first": _num(arr[0]), "last": _num(arr[-1]), "n": int(len(arr))}
    listed = getattr(seg._source, "listed", ())  # noqa: SLF001 - JPK sources list channels
    return {"kind": seg.kind, "num_points": seg.num_points,
            "duration": _num(seg.settings.duration), "speed": _num(seg.settings.speed),
            "channels": channels,
            "missing_channels": [c for c in listed if c not in seg.channel_names],
            "notes": notes}


def _curve(curve: Curve) -> dict:
    md = curve.metadata
    return {"index": md.curve_index, "index_folder": md.index_folder,
            "spring_constant": md.spring_constant, "sensitivity": md.sensitivity,
            "calibration_source": md.calibration_source,
            "position": list(md.position) if md.position else None,
            "position_index": md.position_index,
            "grid_index": list(md.grid_index) if md.grid_index else None,
            "segments": [_segment(s) for s in curve.segments]}


def describe(path: Path, *, spring_constant: float | None = None,
             sensitivity: float | None = None, curves: list[int] | None = None,
             allow_truncated: bool = False) -> dict:
    """The JSON-ready description of one file (see the module docstring)."""
    cl = load(path, spring_constant=spring_constant, sensitivity=sensitivity,
              allow_truncated=allow_truncated)
    with cl:
        chosen = curves if curves is not None else range(len(cl))
        first = cl[0].metadata if len(cl) else None
        return {"file": str(path), "format": first.format if first else None,
                "n_curves": len(cl),
                "instrument": first.instrument if first else None,
                "software": first.software if first else None,
                "grid_shape": list(first.grid_shape) if first and first.grid_shape else None,
                "curves": [_curve(cl[i]) for i in chosen]}


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.6g}"


def _print_text(d: dict, shown: int | None) -> None:
    print(f"{d['file']}: {d['format']}, {d['n_curves']} curve(s)"
          + (f", grid {d['grid_shape'][0]}×{d['grid_shape'][1]}" if d["grid_shape"] else ""))
    print(f"  instrument {d['instrument'] or '-'}, software {d['software'] or '-'}")
    curves = d["curves"] if shown is None else d["curves"][:shown]
    for c in curves:
        pos = (f"({c['position'][0]:.6g}, {c['position'][1]:.6g}) m" if c["position"] else "-")
        print(f"  curve {c['index']}"
              + (f" (index/{c['index_folder']})" if c["index_folder"] is not None else "")
              + f": k = {_fmt(c['spring_constant'])} N/m, s = {_fmt(c['sensitivity'])} m/V, "
              f"position {pos}"
              + (f", grid {tuple(c['grid_index'])}" if c["grid_index"] else ""))
        for j, s in enumerate(c["segments"]):
            print(f"    segment {j} {s['kind']:<8} {s['num_points']:>7} points  "
                  f"{_fmt(s['duration'])} s")
            for name, ch in s["channels"].items():
                print(f"      {name:<32} [{ch['slot']}, {ch['unit']}] "
                      f"{_fmt(ch['first'])} … {_fmt(ch['last'])}")
            for m in s["missing_channels"]:
                print(f"      {m:<32} (listed, data file absent)")
            for note in s["notes"]:
                print(f"      note: {note}")
    if shown is not None and len(d["curves"]) > shown:
        print(f"  … {len(d['curves']) - shown} more curves (use --curve N or --json)")


def run(args: argparse.Namespace) -> int:
    failed = 0
    for path in args.files:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                d = describe(path, spring_constant=args.spring_constant,
                             sensitivity=args.sensitivity, curves=args.curve,
                             allow_truncated=args.allow_truncated)
            for w in caught:
                print(f"afmconfocal info: warning: {w.message}", file=sys.stderr)
        except (LoaderError, IndexError) as exc:
            print(f"afmconfocal info: error: {exc}", file=sys.stderr)
            failed += 1
            continue
        if args.json:
            print(json.dumps(d))
        else:
            _print_text(d, None if args.curve else TEXT_CURVES)
    return 1 if failed else 0
