"""Self-contained HTML reports of measured against simulated results.

:func:`write_report` draws the figures (PNG files beside the page) and writes
``index.html`` with every image embedded (base64), so the page can be mailed or
archived as one file. Figures (when their data are given):

* measured against simulated F_L(x) for each lateral test with a scene,
* F_peak against d/R and against v, measured and simulated (Fig. 2d / 3d style),
* fold size and F_peak against σ_max (Fig. 5),
* the fold map in the (σ_max, W_ad) plane,
* confocal overlay frames beside simulated εxx snapshots,
* modulus and contact-point maps of indentation force maps, and E from indentation
  against 3·G of the rheology's Prony fit,
* tables: the batch, the simulated scenes (with wall time), mesh convergence / accuracy
  against cost.

matplotlib is imported only here; numerical modules never import this one.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.util.atomic import write_text
from afmconfocal.util.figures import _pyplot, save_figure

__all__ = ["SimulatedCurve", "MeasuredCurve", "ReportData", "write_report"]


@dataclass
class MeasuredCurve:
    """A measured lateral test: F_L (N) against x (m)."""

    label: str
    x_m: np.ndarray
    force_N: np.ndarray
    d_over_R: float | None = None
    v_m_per_s: float | None = None
    F_peak_N: float | None = None


@dataclass
class SimulatedCurve:
    """A simulated scene: its meta, summary and history (x_m, F_lateral_N)."""

    label: str
    meta: dict
    summary: dict
    x_m: np.ndarray
    force_N: np.ndarray
    run_dir: Path | None = None
    measured: str | None = None  # label of the measured curve it was made for


@dataclass
class ReportData:
    """Everything a report shows (each part optional)."""

    title: str = "afmconfocal report"
    batch: pd.DataFrame | None = None
    measured: Sequence[MeasuredCurve] = ()
    simulated: Sequence[SimulatedCurve] = ()
    prony_plot: Path | None = None
    confocal_frames: Sequence[Path] = ()
    convergence: pd.DataFrame | None = None
    fold_map: pd.DataFrame | None = None
    notes: Sequence[str] = ()
    extra_tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    modulus_maps: Sequence[Path] = ()
    modulus_comparison: pd.DataFrame | None = None
    modulus_notes: Sequence[str] = ()
    #: levels used, the ``auto`` choice and the finer-level rerun (workflow/accuracy.py)
    accuracy: object | None = None
    #: measured against simulated per lateral test (:mod:`afmconfocal.workflow.agreement`)
    agreement: pd.DataFrame | None = None
    #: HTML sections of other packages (e.g. :mod:`afmconfocal.fit.report_section`)
    sections: Sequence[str] = ()


def _reached(s: SimulatedCurve) -> bool:
    """The scene's slide passed its static-friction peak (else F_peak is no peak)."""
    from afmconfocal.workflow.accuracy import peak_reached

    return s.summary.get("F_peak_N") is not None and peak_reached(s.summary, s.x_m, s.force_N)


def _fig_lateral(data: ReportData, path: Path) -> Path | None:
    pairs = [(m, [s for s in data.simulated if s.measured == m.label]) for m in data.measured]
    pairs = [(m, ss) for m, ss in pairs if ss]
    if not pairs:
        return None
    plt = _pyplot()
    n = len(pairs)
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    for ax, (m, ss) in zip(axes.flat, pairs, strict=False):
        ax.plot(m.x_m * 1e6, m.force_N * 1e9, color="0.2", lw=0.8, label="measured")
        for s in ss:
            ax.plot(s.x_m * 1e6, s.force_N * 1e9, lw=1.2,
                    label=f"simulated ({', '.join(s.meta.get('effects', [])) or 'fem'})"
                    + ("" if _reached(s) else ", peak not reached"))
        ax.set_title(m.label, fontsize=8)
        ax.set_xlabel("x (µm)")
        ax.set_ylabel("F_L (nN)")
        ax.legend(fontsize=6)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.1, top=0.92, wspace=0.3, hspace=0.5)
    return save_figure(fig, path)


def _fig_peaks(data: ReportData, path: Path) -> Path | None:

    meas = [m for m in data.measured if m.F_peak_N is not None and m.d_over_R is not None]
    sims = [s for s in data.simulated if s.summary.get("F_peak_N") is not None]
    unpeaked = [s for s in sims if not _reached(s)]  # a slide's end is a lower bound
    sims = [s for s in sims if s not in unpeaked]
    if not meas and not sims and not unpeaked:
        return None
    plt = _pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8.4, 3.4))
    for group, marker, label in ((meas, "o", "measured"), (sims, "s", "simulated"),
                                 (unpeaked, "^", "simulated, no peak (F_L max: lower bound)")):
        if not group:
            continue
        if group is meas:
            dr = [m.d_over_R for m in group]
            v = [m.v_m_per_s for m in group]
            fp = [m.F_peak_N for m in group]
        else:
            dr = [s.meta.get("d_over_R") for s in group]
            v = [s.meta.get("v_m_per_s") for s in group]
            fp = [s.summary["F_peak_N"] for s in group]
        a1.plot(dr, np.array(fp) * 1e9, marker, mfc="none" if group is not meas else None,
                label=label)
        a2.plot(np.array(v, dtype=float) * 1e6, np.array(fp) * 1e9, marker,
                mfc="none" if group is not meas else None, label=label)
    a1.set_xlabel("d/R")
    a2.set_xlabel("v (µm/s)")
    speeds = [x for m in meas for x in [m.v_m_per_s] if x] + [
        x for s in sims for x in [s.meta.get("v_m_per_s")] if x]
    if speeds and max(speeds) > 3 * min(speeds):  # decades of speed: a log axis
        a2.set_xscale("log")
    else:  # one speed (measured within 0.1 %): plain numbers, no offset
        a2.ticklabel_format(axis="x", style="plain", useOffset=False)
    for a in (a1, a2):
        a.set_ylabel("F_peak (nN)")
        a.legend(fontsize=7)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.15, top=0.95, wspace=0.3)
    return save_figure(fig, path)


def _fig_sigma(data: ReportData, path: Path) -> Path | None:
    """Fig. 5c style: F_peak and the fold size at F_peak against σ_max, one line per
    sweep that varies σ_max (open triangles: no peak reached, F_L max a lower bound; fold
    sizes only from levels that classify folds)."""
    from afmconfocal.simulate.levels import resolves_folds

    groups: dict[str, list] = {}
    for s in data.simulated:
        if s.meta.get("sigma_max_Pa") is not None:
            groups.setdefault(str(s.meta.get("sweep", s.meta.get("name", ""))), []).append(s)
    groups = {k: g for k, g in groups.items()
              if len({s.meta["sigma_max_Pa"] for s in g}) >= 2}
    if not groups:
        return None
    plt = _pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8.4, 3.4))
    for k, (name, rows) in enumerate(sorted(groups.items())):
        sig = np.array([s.meta["sigma_max_Pa"] for s in rows]) / 1e3
        fp = np.array([s.summary.get("F_peak_N") or np.nan for s in rows], dtype=float) * 1e9
        # a fold size only where the level classifies folds (else not drawn)
        fold = np.array([(s.summary.get("fold_size_at_peak_m",
                                        s.summary.get("fold_size_max_m")) or 0.0)
                         if resolves_folds(s.meta) else np.nan for s in rows], dtype=float) * 1e6
        order = np.argsort(sig)
        open_ = np.array([not _reached(s) for s in rows])[order]
        a1.plot(sig[order], fp[order], "-", color=f"C{k}", label=name)
        a1.plot(sig[order][~open_], fp[order][~open_], "o", color=f"C{k}")
        a1.plot(sig[order][open_], fp[order][open_], "^", mfc="none", color=f"C{k}")
        a2.plot(sig[order], fold[order], "s--", color=f"C{k}", label=name)
    a1.set_ylabel("F_peak (nN)")
    a2.set_ylabel("fold size at F_peak (µm)")
    for ax in (a1, a2):
        ax.set_xlabel("interfacial strength σ_max (kPa)")
        ax.legend(fontsize=7)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.15, top=0.95, wspace=0.3)
    return save_figure(fig, path)


def _fig_fold_map(data: ReportData, path: Path) -> Path | None:
    fm = data.fold_map
    if fm is None or fm.empty:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 3.6))
    folded = fm["fold_detected"].astype(bool)
    ax.plot(fm.loc[folded, "sigma_max_Pa"] / 1e3, fm.loc[folded, "W_ad_J_m2"] * 1e3, "o",
            color="C3", label="folds")
    ax.plot(fm.loc[~folded, "sigma_max_Pa"] / 1e3, fm.loc[~folded, "W_ad_J_m2"] * 1e3, "o",
            mfc="none", color="C0", label="no fold")
    if "boundary_sigma_Pa" in fm:
        b = fm.dropna(subset=["boundary_sigma_Pa"]).drop_duplicates("W_ad_J_m2")
        ax.plot(b["boundary_sigma_Pa"] / 1e3, b["W_ad_J_m2"] * 1e3, "kx-", lw=1,
                label="boundary")
    ax.set_xlabel("σ_max (kPa)")
    ax.set_ylabel("W_ad (mJ/m²)")
    ax.legend(fontsize=7)
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.15, top=0.95)
    return save_figure(fig, path)


def _fig_convergence(data: ReportData, path: Path) -> Path | None:
    from afmconfocal.workflow.accuracy import guard_fold_columns

    cv = data.convergence
    if cv is None or len(cv) < 2:
        return None
    cv = guard_fold_columns(cv, for_plot=True)  # no fold size from a mesh that cannot see it
    plt = _pyplot()
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(11.0, 3.4))
    for k, (name, g) in enumerate(cv.groupby("sweep", sort=True)):
        h = g.surface_element_m.to_numpy(float) * 1e6
        # a run cut by its wall-time budget or a failed increment may not have peaked
        cut = (g.status.fillna("").str.contains("wall-time|below the minimum").to_numpy()
               if "status" in g else np.zeros(len(g), bool))
        col = f"C{k}"
        sizes_g = np.unique(h)  # several runs per size (mesh_shift): the line joins medians
        for ax, y in ((a1, g.F_peak_N.to_numpy(float) * 1e9),
                      (a2, g.fold_size_at_peak_m.to_numpy(float) * 1e6
                       if "fold_size_at_peak_m" in g else None),
                      (a3, g.wall_time_s.to_numpy(float))):
            if y is None:
                continue
            med = [np.nanmedian(ys) if np.isfinite(ys).any() else np.nan
                   for ys in (y[h == v] for v in sizes_g)]
            ax.plot(sizes_g, med, "-", color=col,
                    label=name if len(sizes_g) == len(h) else f"{name} (median)")
            ax.plot(h[~cut], y[~cut], "o", color=col)
            ax.plot(h[cut], y[cut], "o", mfc="none", color=col)
    a1.set_ylabel("F_peak (nN)")
    a2.set_ylabel("fold size at F_peak (µm)")
    a3.set_ylabel("wall time (s)")
    a3.set_yscale("log")
    sizes = np.unique(cv.surface_element_m.to_numpy(float) * 1e6)
    for ax in (a1, a2, a3):
        ax.set_xscale("log")
        ax.xaxis.set_minor_locator(plt.NullLocator())
        ax.set_xticks(sizes, [f"{v:g}" for v in sizes], fontsize=7)
        ax.set_xlabel("surface element size (µm)")
        ax.invert_xaxis()
    a1.legend(fontsize=7)
    fig.subplots_adjust(left=0.07, right=0.99, bottom=0.16, top=0.95, wspace=0.32)
    return save_figure(fig, path)


def _img(path: Path | None, caption: str) -> str:
    if path is None or not Path(path).is_file():
        return ""
    b64 = base64.b64encode(Path(path).read_bytes()).decode()
    return (f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{b64}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _table(df: pd.DataFrame | None, title: str, table_id: str | None = None) -> str:
    if df is None or df.empty:
        return ""
    # a callable: pandas calls it on the floats of mixed columns too (a fold outcome column
    # with "not resolved at this level" in it)
    return f"<h2>{html.escape(title)}</h2>" + df.to_html(
        index=False, float_format="{:.4g}".format, na_rep="", border=0, table_id=table_id)


def _sim_table(data: ReportData) -> pd.DataFrame | None:
    """The simulated scenes in display units (the unit in each header); F_peak and x_peak
    only for a scene that reached its peak."""
    if not data.simulated:
        return None
    from afmconfocal.workflow.accuracy import fold_claim

    def scaled(v, k):
        return None if v is None else float(v) * k

    rows = []
    for s in data.simulated:
        sm, me = s.summary, s.meta
        peak = _reached(s)  # a maximum at the end of the slide is a lower bound, not a peak
        rows.append({"scene": s.label, "effects": ", ".join(me.get("effects", [])),
                     "level": me.get("level"), "d/R": me.get("d_over_R"),
                     "v (µm/s)": scaled(me.get("v_m_per_s"), 1e6),
                     "σ_max (kPa)": scaled(me.get("sigma_max_Pa"), 1e-3),
                     "W_ad (mJ/m²)": scaled(me.get("W_ad_J_m2"), 1e3),
                     "F_peak (nN)": scaled(sm.get("F_peak_N"), 1e9) if peak else None,
                     "x_peak (µm)": scaled(sm.get("x_peak_m"), 1e6) if peak else None,
                     "peak reached": peak,
                     # a fold outcome only from a level that can classify folds
                     "fold detected": fold_claim(me, sm.get("fold_detected")),
                     "fold before peak": fold_claim(me, sm.get("fold_before_peak")),
                     "fold size at peak (µm)": fold_claim(
                         me, scaled(sm.get("fold_size_at_peak_m"), 1e6)),
                     "fold size max (µm)": fold_claim(
                         me, scaled(sm.get("fold_size_max_m"), 1e6)),
                     "DOFs": sm.get("dofs"), "wall time (s)": sm.get("wall_time_s")})
    return pd.DataFrame(rows)


_CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}
figure{display:inline-block;margin:0.5em;vertical-align:top}img{max-width:100%}
figcaption{font-size:0.8em;color:#555}table{border-collapse:collapse;font-size:0.8em}
td,th{padding:2px 6px;border-bottom:1px solid #ddd}.frames img{max-width:48%}"""


# Marks on <body> how many images the browser decoded (read by the headless-browser test).
_CHECK = """<script>window.addEventListener('load',function(){var im=document.images,ok=0;
for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0)ok++;}
document.body.setAttribute('data-images',ok+'/'+im.length);});</script>"""


def write_report(data: ReportData, out_dir: str | Path) -> Path:
    """Draw the figures into ``out_dir`` and write ``out_dir/index.html`` (atomically).

    Returns
    -------
    Path
        The page.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = [
        (_fig_lateral(data, out / "lateral_measured_vs_simulated.png"),
         "Lateral force against lateral displacement: measured and simulated"),
        (_fig_peaks(data, out / "peak_force.png"),
         "F_peak against d/R and v (filled: measured, open: simulated)"),
        (_fig_sigma(data, out / "sigma_max.png"),
         "F_peak and fold size at F_peak against σ_max (one line per sweep)"),
        (_fig_fold_map(data, out / "fold_map.png"), "Fold map in the (σ_max, W_ad) plane"),
        (_fig_convergence(data, out / "mesh_convergence.png"),
         "Mesh convergence and its cost (open markers: stopped by the wall-time budget "
         "or a failed increment, possibly before the peak)"),
    ]
    parts = [f"<h1>{html.escape(data.title)}</h1>"]
    parts += [f"<p>{html.escape(n)}</p>" for n in data.notes]
    parts += [_img(p, c) for p, c in figs]
    if data.prony_plot:
        parts.append(_img(Path(data.prony_plot), "Prony fit of the rheology"))
    if data.modulus_maps or data.modulus_comparison is not None:
        parts.append("<h2>Indentation modulus</h2>")
        parts += [_img(Path(p), f"Young's modulus (kPa) and contact-point height (µm) over "
                                f"the grid: {Path(p).name.removesuffix('.modulus.png')}")
                  for p in data.modulus_maps]
        parts += [f"<p>{html.escape(n)}</p>" for n in data.modulus_notes]
        if data.modulus_comparison is not None and not data.modulus_comparison.empty:
            parts.append(data.modulus_comparison.to_html(index=False, float_format="%.4g",
                                                         na_rep="", border=0))
    frames = [Path(p) for p in data.confocal_frames]
    sims_with_runs = [s for s in data.simulated if s.run_dir and (s.run_dir / "fig3.png")
                      .is_file()]
    if frames or sims_with_runs:
        parts.append("<h2>Confocal frames and simulated ε<sub>xx</sub></h2><div class=frames>")
        parts += [_img(p, f"confocal: {p.parent.name}/{p.name}") for p in frames]
        parts += [_img(s.run_dir / "fig3.png", f"simulated: {s.label}") for s in sims_with_runs]
        parts.append("</div>")
    parts.append(_table(data.agreement, "Measured against simulated, per lateral test "
                        "(display units)", table_id="agreement"))
    parts.append(_table(_sim_table(data), "Simulated scenes"))
    if data.simulated or data.accuracy is not None:
        from afmconfocal.workflow.accuracy import section_html

        parts.append(section_html(data.simulated, data.accuracy, out, img=_img, table=_table))
    from afmconfocal.workflow.accuracy import guard_fold_columns

    parts.append(_table(guard_fold_columns(data.convergence),
                        "Mesh convergence: what accuracy costs in time"))
    for title, df in data.extra_tables.items():
        parts.append(_table(df, title))
    parts += list(data.sections)
    parts.append(_table(data.batch, "Analysed files"))
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>"
            f"{html.escape(data.title)}</title><style>{_CSS}</style></head><body>"
            + "\n".join(p for p in parts if p) + _CHECK + "</body></html>\n")
    return write_text(out / "index.html", page)
