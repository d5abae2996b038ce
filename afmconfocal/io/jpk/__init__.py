"""JPK Instruments (Bruker) force-spectroscopy files: binary zips, text exports,
thermal-noise exports, and a writer."""

from afmconfocal.io.jpk.binary import read_jpk_binary
from afmconfocal.io.jpk.text_export import read_jpk_text, write_jpk_text
from afmconfocal.io.jpk.thermal import ThermalNoise, read_thermal_noise
from afmconfocal.io.jpk.writer import (
    WriterCurve,
    WriterSegment,
    write_jpk_force,
    write_jpk_force_map,
)

__all__ = ["read_jpk_binary", "read_jpk_text", "write_jpk_text", "read_thermal_noise",
           "ThermalNoise", "WriterCurve", "WriterSegment", "write_jpk_force",
           "write_jpk_force_map"]
