"""A virtual lab: the instrument files the lab would have recorded of a fem experiment.

From a finished fem run (its history, snapshots and scene) the virtual instruments write
files the project's own loaders and the labs' tools read, with the truth beside them,
so that the analysis chain can be checked against the physics fem computed:

* :mod:`.lateral`: a JPK lateral test (approach, dwell, lateral translation, retract);
* :mod:`.calibration`: friction loops of the same lever on glass (μ = 0.4);
* :mod:`.confocal`: an x-z-t stack rendered from the deformed mesh;
* :mod:`.normal`: a normal approach/retract curve (JKR sphere, lever in series);
* :mod:`.rheometer`: a G′, G″ sweep of the substrate's Prony series;
* :mod:`.lab`: :func:`write_virtual_lab`, all of them for one or more runs
  (``afmconfocal virtual RESULT_DIR... --out DIR``).

The instruments are :class:`Lever` and :class:`Microscope` (:mod:`.instruments`); a run
is a :class:`FemResult` (:mod:`.result`, which also states the 2D → 3D force conversion).
"""

from afmconfocal.virtual.instruments import LEVER, MICROSCOPE, Lever, Microscope
from afmconfocal.virtual.lab import INSTRUMENTS, write_virtual_lab
from afmconfocal.virtual.result import FemResult, ResultError, line_to_total, load_result

__all__ = ["Lever", "Microscope", "LEVER", "MICROSCOPE", "FemResult", "ResultError",
           "load_result", "line_to_total", "write_virtual_lab", "INSTRUMENTS"]
