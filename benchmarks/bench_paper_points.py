"""The paper's points (``pipelines/paper_fig5.toml``) from two result stores, scene by scene:
fold outcome, F_peak, Newton iterations and wall time of each code (issue 23's first
acceptance point: outcomes unchanged, F_peak within 1 %, 13 scenes in under 6 minutes).

Usage::

    afmconfocal run pipelines/paper_fig5.toml --out NEW            # this code
    PYTHONPATH=OLD_TREE python -m afmconfocal run OLD_TREE/pipelines/paper_fig5.toml --out OLD
    python benchmarks/bench_paper_points.py NEW/store OLD/store

(``OLD_TREE`` e.g. ``git archive 1e0fc21 | tar -x -C OLD_TREE``, the code before the issue.)
Scenes are matched by their sweep, σ_max, W_ad, d/R and v; the pipeline's own wall time
is in each run's last line ("... s → .../index.html"). Run each pipeline alone on the machine.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, table_head  # noqa: E402


def scenes(store: Path) -> dict[tuple, dict]:
    """(sweep, σ_max Pa, W_ad J/m², d/R, v m/s) → summary of every finished scene."""
    out = {}
    for p in sorted(Path(store).glob("*/summary.json")):
        if p.parent.name.startswith("."):
            continue
        s = json.loads(p.read_text())
        m = s.get("meta", {})
        out[(m.get("sweep"), m.get("sigma_max_Pa"), m.get("W_ad_J_m2"), m.get("d_over_R"),
             m.get("v_m_per_s"))] = s
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("new", type=Path, help="the store of this code's run")
    ap.add_argument("old", type=Path, help="the store of the other code's run")
    a = ap.parse_args(argv)
    new, old = scenes(a.new), scenes(a.old)
    print(machine_line("bench_paper_points", f"{a.new} against {a.old}"))
    print(table_head("sweep", "σ_max (kPa)", "W_ad (mJ/m²)", "d/R", "v (µm/s)",
                     "fold before peak: new / old", "F_peak new / old (nN)", "ratio − 1 (%)",
                     "Newton iterations new / old", "wall new / old (s)"))
    same = within = both = 0
    wall = [0.0, 0.0]
    for k in sorted(new, key=lambda k: (str(k[0]), k[1] or 0, k[2] or 0, k[3] or 0, k[4] or 0)):
        s, t = new[k], old.get(k, {})
        fn, fo = s.get("F_peak_N"), t.get("F_peak_N")
        wall[0] += s.get("wall_time_s") or 0.0
        wall[1] += t.get("wall_time_s") or 0.0
        if t:
            both += 1
            same += bool(s.get("fold_before_peak")) == bool(t.get("fold_before_peak"))
        r = fn / fo - 1 if fn and fo else None
        within += r is not None and abs(r) <= 0.01
        print(f"| {k[0]} | {(k[1] or 0) / 1e3:g} | {(k[2] or 0) * 1e3:g} | {k[3]} | "
              f"{(k[4] or 0) * 1e6:g} | {s.get('fold_before_peak')} / "
              f"{t.get('fold_before_peak', '–')} | {(fn or 0) * 1e9:.1f} / "
              f"{(fo or 0) * 1e9:.1f} | {'–' if r is None else f'{100 * r:+.2f}'} | "
              f"{s.get('newton_iterations')} / {t.get('newton_iterations', '–')} | "
              f"{s.get('wall_time_s', 0):.0f} / {t.get('wall_time_s', 0):.0f} |")
    print(f"\nfold outcome the same on {same} of {both}; F_peak within 1 % on {within} of "
          f"{both}; sum of the scenes' wall times {wall[0]:.0f} / {wall[1]:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
