"""``fem`` command line (placeholder until the fem core lands)."""

from __future__ import annotations

import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``fem`` command line."""
    print("fem: no subcommands yet", file=sys.stderr)
    return 2
