"""JPK Instruments (Bruker) force-spectroscopy files: binary zips, text exports, writer."""

from afmconfocal.io.jpk.binary import read_jpk_binary
from afmconfocal.io.jpk.writer import (
    WriterCurve,
    WriterSegment,
    write_jpk_force,
    write_jpk_force_map,
)

__all__ = ["read_jpk_binary", "WriterCurve", "WriterSegment", "write_jpk_force",
           "write_jpk_force_map"]
