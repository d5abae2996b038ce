"""Write ``pipelines/fold_boundary.toml``: the paper's Fig. 5 points for each substrate
element x cohesive-law variant (issue 25, point 3).

Usage::

    python pipelines/make_fold_boundary.py [--elements q1p0 q1p0r] [--variants ...]
                                           [--sizes 0.4e-6 0.25e-6]
                                           [--shifts 0 0.05e-6 0.1e-6 0.15e-6]
                                           [--out pipelines/fold_boundary.toml]

Every (element, variant) pair gets four sweeps (Fig. 5c, 5d with Supplementary Note 2's
8 kPa in 5c, 5e, 5f), each over the surface element sizes and mesh shifts, and the
paper's outcomes as ``[[expect]]`` tables, so the report's outcome table lists each point
per pair, size and shift. The element and the cohesive variant enter through the
sweep's own ``scene`` table (``[mesh] element``, ``[interface]`` keys); nothing is tuned.
"""

from __future__ import annotations

import argparse
from pathlib import Path

#: Cohesive-law variants: name -> [interface] keys (fem.physics.cohesive.MixedModeLaw).
VARIANTS = {
    "default": {},
    "quads": {"initiation": "quadratic"},
    "bk": {"evolution": "bk", "bk_exponent": 2.0, "shear_fracture_ratio": 1.0},
    "shear_half": {"shear_strength_ratio": 0.5, "shear_stiffness_ratio": 0.5},
    "no_compression_damage": {"compression_damage": False},
}

#: The paper's points: sweep suffix -> (axes, expectations [(match, fold, source)]).
POINTS = {
    "fig5c": ({"sigma_max": [2.5e3, 5.5e3, 8e3], "delta_f": [2e-6]},
              [({"sigma_max": 2.5e3}, False, "Fig. 5c"), ({"sigma_max": 5.5e3}, True, "Fig. 5c"),
               ({"sigma_max": 8e3}, True, "Supplementary Note 2")]),
    "fig5d": ({"sigma_max": [2.5e3, 5.5e3], "W_ad": [5e-3]},
              [({"sigma_max": 2.5e3}, False, "Fig. 5d"), ({"sigma_max": 5.5e3}, True, "Fig. 5d")]),
    "fig5e": ({"sigma_max": [3e3], "W_ad": [1e-3, 4e-3, 8e-3, 15e-3]},
              [({}, False, "Fig. 5e")]),
    "fig5f": ({"sigma_max": [6e3], "W_ad": [1e-3, 15e-3]}, [({}, True, "Fig. 5f")]),
}


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return f"{v:g}"


def _inline(d: dict) -> str:
    return "{ " + ", ".join(f"{k} = {_value(v)}" for k, v in d.items()) + " }"


def render(elements, variants, sizes, shifts) -> str:
    """The pipeline TOML text."""
    n = sum(len(ax["sigma_max"]) * len(ax.get("W_ad", [0])) for ax, _ in POINTS.values())
    runs = n * len(sizes) * len(shifts) * len(elements) * len(variants)
    out = [
        "# Issue 25 point 3: which modelling choice decides the fold boundary. The paper's Fig. 5",
        "# points (5c with Supplementary Note 2's 8 kPa, 5d, 5e, 5f) for each substrate element",
        "# ([mesh] element) x cohesive-law variant ([interface] keys,",
        "# fem.physics.cohesive.MixedModeLaw),",
        "# at each surface element size with the mesh moved along x (mesh_shift, m). Written by",
        "# pipelines/make_fold_boundary.py (edit that, not this file). Elastic 1.89 kPa,",
        "# R = 8.5 um, d = 0.4 R, K = 2e11 N/m³, v = 1 um/s, 200 x 50 um; the paper scenes'",
        "# solver settings.",
        f"# {runs} runs: about 2 min each at 0.4 um and 10 min at 0.25 um on one core (hours).",
        "# Variants: " + "; ".join(f"{k} = {_inline(v) if v else 'the default law'}"
                                   for k, v in variants.items()) + ".",
        "[pipeline]",
        'name = "fold_boundary"',
        'level = "standard"',
        "jobs = 2",
        "",
        "[scene]                  # merged into every scene below",
        'loading = { stop = "peak" }',
        "damping = { factor = 0.01, max_scale = 64 }",
        "solver = { rtol = 1e-4, max_increment = 0.05, min_increment = 1e-7, "
        "max_iterations = 20, max_wall_time = 3300 }",
        "",
    ]
    expects = []
    for el in elements:
        for vname, keys in variants.items():
            # today's element and law add no keys: their scenes hash as paper_fig5.toml's
            scene = {"mesh": {"element": el}} if el != "q1p0" else {}
            if keys:
                scene["interface"] = keys
            sc = "{ " + ", ".join(f"{t} = {_inline(v)}" for t, v in scene.items()) + " }"
            for point, (axes, exp) in POINTS.items():
                name = f"{el}_{vname}_{point}"
                out += ["[[sweep]]", f'name = "{name}"', "d_over_R = [0.4]", "v = [1e-6]"]
                out += [f"{k} = {_value(v)}" for k, v in axes.items()]
                out += ["slide_distance = 20e-6", f"surface_element = {_value(list(sizes))}",
                        f"mesh_shift = {_value(list(shifts))}"]
                out += [f"scene = {sc}", ""] if scene else [""]
                for match, fold, source in exp:
                    expects += ["[[expect]]", f'sweep = "{name}"']
                    expects += [f"{k} = {_value(v)}" for k, v in match.items()]
                    expects += [f"fold = {_value(fold)}", f'source = "{source} ({el}, {vname})"',
                                ""]
    out += ["# The paper's outcomes (a fold at or before F_peak or not), per element and variant,",
            "# for every size and shift", ""] + expects
    out += ["[report]",
            'title = "Which modelling choice decides the fold boundary: element x cohesive law"',
            ""]
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--elements", nargs="*", default=["q1p0", "q1p0r"])
    p.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument("--sizes", nargs="*", type=float, default=[0.4e-6, 0.25e-6], help="m")
    p.add_argument("--shifts", nargs="*", type=float, default=[0.0, 0.05e-6, 0.1e-6, 0.15e-6],
                   help="m")
    p.add_argument("--out", type=Path,
                   default=Path(__file__).resolve().parent / "fold_boundary.toml")
    a = p.parse_args(argv)
    text = render(a.elements, {k: VARIANTS[k] for k in a.variants}, a.sizes, a.shifts)
    tmp = a.out.with_name(f".{a.out.name}.tmp")
    tmp.write_text(text)
    tmp.replace(a.out)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
