"""Benchmark: what each physical effect of a scene costs in time.

Run::

    python benchmarks/bench_effects.py [--surface-element 1e-6] [--slide 3e-6]

The same indentation (d/R = 0.4, v = 1 µm/s, a short slide) is simulated with
the effects added one at a time — elastic substrate, + cohesive adhesion,
+ self-contact, + Prony viscoelasticity (the paper's series), + damping, + a
stiff layer — and the wall time, increments, Newton iterations and F_peak of
each run are printed, with the ratio to the elastic run. Effects that are off
are absent from the model, so they cost nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from _common import machine_line

from afmconfocal.simulate import Effects, make_scene, simulate

PAPER_SERIES = {  # Supplementary Table 1 (G_inf 1.89 kPa and six modes)
    "schema": "afmconfocal.prony/1", "modulus": "G", "G_inf_Pa": 1890.0, "n_modes": 6,
    "modes": [{"G_Pa": 31.3e3, "tau_s": 0.0021}, {"G_Pa": 1.207e3, "tau_s": 0.1264},
              {"G_Pa": 2.65e3, "tau_s": 0.249}, {"G_Pa": 0.617e3, "tau_s": 0.7953},
              {"G_Pa": 0.324e3, "tau_s": 8.07}, {"G_Pa": 0.2e3, "tau_s": 222.0}],
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--surface-element", type=float, default=1e-6, help="m")
    ap.add_argument("--slide", type=float, default=3e-6, help="slide distance, m")
    args = ap.parse_args(argv)
    print(machine_line("bench_effects", f"surface element {args.surface_element:g} m, "
                       f"slide {args.slide:g} m, d/R 0.4, v 1 um/s"))
    with tempfile.TemporaryDirectory() as tmp:
        fit = Path(tmp) / "paper.json"
        fit.write_text(json.dumps(PAPER_SERIES))
        cases = [
            ("elastic (frictionless contact)", Effects(self_contact="off")),
            ("+ adhesion (sigma_max 5.5 kPa)", Effects(sigma_max=5.5e3, self_contact="off")),
            ("+ self-contact", Effects(sigma_max=5.5e3, self_contact="on")),
            ("+ Prony viscoelasticity", Effects(prony=str(fit), sigma_max=5.5e3,
                                                self_contact="on")),
            ("+ damping", Effects(prony=str(fit), sigma_max=5.5e3, self_contact="on",
                                  damping=0.05)),
            ("+ stiff layer (50 nm, x100)", Effects(prony=str(fit), sigma_max=5.5e3,
                                                     self_contact="on", damping=0.05,
                                                     layer=(50e-9, 100.0))),
        ]
        print(f"{'scene':<34} {'wall s':>8} {'x elastic':>9} {'incr':>5} {'Newton':>6} "
              f"{'F_peak nN':>10} {'status'}")
        ref = None
        for name, eff in cases:
            sc = make_scene(d_over_R=0.4, v=1e-6, effects=eff, slide_distance=args.slide)
            sc["mesh"]["surface_element"] = args.surface_element
            _, s = simulate(sc, Path(tmp) / "store")
            ref = ref or s["wall_time_s"]
            fp = s.get("F_peak_N")
            print(f"{name:<34} {s['wall_time_s']:8.1f} {s['wall_time_s'] / ref:9.2f} "
                  f"{s['increments']:5d} {s['newton_iterations']:6d} "
                  f"{'' if fp is None else f'{fp * 1e9:10.3f}'} {s['message']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
