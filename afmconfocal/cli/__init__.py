"""The ``afmconfocal`` command line.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds its parser and sets ``func`` (a callable
taking the parsed ``argparse.Namespace`` and returning an exit code).
Add a new subcommand by adding its module name to :data:`SUBCOMMANDS`.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

__all__ = ["main", "build_parser", "SUBCOMMANDS"]

#: Modules of :mod:`afmconfocal.cli` that each register one subcommand.
SUBCOMMANDS: tuple[str, ...] = ("info", "synth", "prony", "batch", "run", "confocal",
                                 "virtual", "fit_interface")


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every registered subcommand."""
    from afmconfocal import __version__

    parser = argparse.ArgumentParser(
        prog="afmconfocal",
        description="Colloidal-probe AFM + confocal analysis of soft contact, adhesion and "
        "friction. SI units in files (m, N, Pa, s).",
    )
    parser.add_argument("--version", action="version", version=f"afmconfocal {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"afmconfocal.cli.{name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print(f"afmconfocal {args.command}: error: out of memory (an input declares more data "
              "than can be held; see the size caps in the README)", file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:  # what a command did not turn into its own message
        if os.environ.get("AFMCONFOCAL_TRACEBACK"):
            raise
        print(f"afmconfocal {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
