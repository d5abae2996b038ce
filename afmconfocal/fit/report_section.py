"""The interface fit as a section of the HTML report (and as a page of its own).

:func:`section_html` draws the figures beside the report and returns the HTML fragment:
the statements (what the data identify), a table of the best interface and the
confidence region in display units, the misfit map and the measured against best-fit
F_L(x), and the evaluated interfaces.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

import pandas as pd

from afmconfocal.fit.result import FitResult
from afmconfocal.util.atomic import write_text

__all__ = ["section_html", "write_section", "summary_table", "evaluations_table"]


def _img(path: Path, caption: str) -> str:
    b64 = base64.b64encode(Path(path).read_bytes()).decode()
    return (f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{b64}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def summary_table(res: FitResult) -> pd.DataFrame:
    """Best interface and the region's intervals, display units in the headers."""
    b, iv = res.best, res.intervals
    rows = []
    for name, key, ik, scale, unit, v in (
            ("σ_max", "sigma_max", "sigma_max_Pa", 1e-3, "kPa", b.sigma_max_Pa),
            ("δ_f", "delta_f", "delta_f_m", 1e6, "µm", b.delta_f_m),
            ("W_ad", "W_ad", "W_ad_J_m2", 1e3, "mJ/m²", b.W_ad_J_m2)):
        rows.append({"parameter": f"{name} ({unit})", "best": v * scale,
                     "region low": iv[ik][0] * scale, "region high": iv[ik][1] * scale,
                     "identified": res.identified[key]})
    return pd.DataFrame(rows)


def evaluations_table(res: FitResult) -> pd.DataFrame:
    """One row per evaluated interface."""
    return pd.DataFrame([{"#": e.index, "phase": e.phase, "σ_max (kPa)": e.sigma_max_Pa / 1e3,
                          "δ_f (µm)": e.delta_f_m * 1e6, "W_ad (mJ/m²)": e.W_ad_J_m2 * 1e3,
                          "misfit": e.misfit,
                          **{f"{k}": v for k, v in e.terms.items()},
                          "new scenes": e.new_scenes} for e in res.evaluations])


def section_html(res: FitResult, out_dir: str | Path, store: str | Path, *,
                 truth: tuple[float, float] | None = None) -> str:
    """The report section (figures written into ``out_dir``)."""
    from afmconfocal.fit.plot import plot_best_fit, plot_misfit_map

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    mp = plot_misfit_map(res, out / "misfit_map.png", truth=truth)
    bf = plot_best_fit(res, store, out / "best_fit.png")
    fmt = {"float_format": "%.4g", "na_rep": "", "border": 0, "index": False}
    parts = ["<h2 id='fit-interface'>Interface fit: σ_max and δ_f from the lateral tests</h2>",
             f"<p>{len(res.evaluations)} interfaces, {res.simulations} simulations "
             f"({res.simulated} run now, the rest from the store), level "
             f"{html.escape(res.config.level)}, simulator "
             f"{html.escape(res.config.simulator)}; {len(res.measurements.lateral)} lateral "
             f"tests; {res.wall_time_s:.0f} s.</p>", "<ul>"]
    parts += [f"<li>{html.escape(s)}</li>" for s in res.statements]
    parts.append("</ul>")
    parts.append(summary_table(res).to_html(**fmt))
    parts.append(_img(mp, "Misfit map with the evaluated interfaces"))
    parts.append(_img(bf, "Measured against best-fit F_L(x)"))
    parts.append("<h3>Evaluated interfaces</h3>" + evaluations_table(res).to_html(**fmt))
    return "\n".join(parts)


_CHECK = """<script>window.addEventListener('load',function(){var im=document.images,ok=0;
for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0)ok++;}
document.body.setAttribute('data-images',ok+'/'+im.length);});</script>"""


def write_section(res: FitResult, out_dir: str | Path, store: str | Path, *,
                  truth: tuple[float, float] | None = None) -> Path:
    """``out_dir/fit_interface.html``: the section as a page of its own."""
    body = section_html(res, out_dir, store, truth=truth)
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>Interface fit</title>"
            "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto}"
            "table{border-collapse:collapse;font-size:0.8em}td,th{padding:2px 6px;"
            "border-bottom:1px solid #ddd}img{max-width:100%}</style></head><body>"
            + body + _CHECK + "</body></html>\n")
    return write_text(Path(out_dir) / "fit_interface.html", page)
