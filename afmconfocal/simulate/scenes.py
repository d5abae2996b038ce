"""Scenes for :mod:`fem` from experiments or from plain TOML.

A scene is a plain mapping of TOML tables (SI units) that ``fem`` reads. It
states its *effects* — viscoelastic or elastic substrate, adhesion (a cohesive
interface) or none, self-contact, a stiff surface layer, damping — and an
*accuracy level* that sets the mesh and the solver tolerance (``fast``: 1 µm surface
elements, ``standard``: 0.4 µm, ``converged``: 0.2 µm, and the levels of
:mod:`afmconfocal.simulate.levels`, whose ``levels.json`` states what each costs, what its
errors against a converged reference are and whether it classifies folds), or ``"auto"``
with a ``tolerance``: the cheapest level whose measured errors meet it.

``fem`` assembles only the items of the enabled effects; an effect that is off
is simply absent from the scene. Every scene made here is validated by
:class:`fem.problem.spec.SceneSpec` (the defaults of fem's keys live there); the defaults of
a simulated experiment (d/R, slide speed and distance) are :data:`PAPER` and
:data:`SLIDE_DISTANCE`, nowhere else.
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from afmconfocal.simulate.levels import LevelTable, choose_level
from fem.problem.spec import SceneError, SceneSpec, default

__all__ = ["LEVELS", "Effects", "make_scene", "scene_from_lateral", "load_scene_file",
           "with_level", "merge_scene", "check_scene", "PAPER", "SLIDE_DISTANCE"]

#: Mesh and solver settings of each accuracy level (``name → {surface_element, rtol}``),
#: read from :mod:`afmconfocal.simulate.levels` (``levels.json``, with what each level
#: resolves and its measured errors) on first use.
LEVELS: Mapping[str, dict[str, float]] = LevelTable()

#: The paper's model (Methods, Supplementary Note 2): geometry, substrate, loading
#: (indented to d/R = 0.4 at 1 um/s, held 17 s, slid at 1 um/s), interface; SI units.
#: These are also the defaults of a scene's d/R and slide speed where a sweep or a lab
#: file leaves them open. The cohesive stiffness is fem's default (:mod:`fem.problem.spec`).
PAPER = {
    "radius": 8.5e-6, "substrate_width": 200e-6, "substrate_thickness": 50e-6,
    "shear_modulus": 1.89e3, "approach_speed": 1e-6, "hold": 17.0,
    "d_over_R": 0.4, "slide_speed": 1e-6,
    "delta_f": 2e-6, "stiffness": default("interface", "stiffness"),
}

#: Slide distance (m) of a scene whose sweep or lab file gives none.
SLIDE_DISTANCE = 10e-6


@dataclass(frozen=True)
class Effects:
    """Which physical effects a scene includes (None / False: off, and costs nothing).

    Attributes
    ----------
    prony : str or None
        Path of a Prony-fit JSON (``afmconfocal prony fit --out``): viscoelastic substrate.
    sigma_max : float or None
        Interfacial strength, Pa (adhesion on when set).
    delta_f : float
        Final separation of the cohesive law, m.
    stiffness : float
        Initial stiffness of the cohesive law, N/m³.
    reversible : bool
        Re-bonding cohesive law (beyond the paper).
    self_contact : str
        ``"auto"`` (with adhesion), ``"on"`` or ``"off"``.
    layer : tuple of float or None
        (thickness m, modulus ratio) of a stiff surface layer.
    damping : float or None
        Viscous damping factor for snap handling (fem's ``[damping] factor``:
        c = factor·μ/(v·H)).
    """

    prony: str | None = None
    sigma_max: float | None = None
    delta_f: float = PAPER["delta_f"]
    stiffness: float = PAPER["stiffness"]
    reversible: bool = False
    self_contact: str = "auto"
    layer: tuple[float, float] | None = None
    damping: float | None = None

    def __post_init__(self) -> None:
        def bad(key: str, why: str) -> SceneError:
            return SceneError(f"must be {why}, not {getattr(self, key)!r}", source="Effects",
                              key=key)

        def number(v) -> bool:
            return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)

        if self.prony is not None and not isinstance(self.prony, str):
            raise bad("prony", "a path (str) or None")
        if self.sigma_max is not None and not (number(self.sigma_max) and self.sigma_max > 0):
            raise bad("sigma_max", "a finite strength > 0 Pa or None")
        for key in ("delta_f", "stiffness"):
            if not (number(getattr(self, key)) and getattr(self, key) > 0):
                raise bad(key, "finite and > 0")
        if not isinstance(self.reversible, bool):
            raise bad("reversible", "true or false")
        if self.self_contact not in ("auto", "on", "off"):
            raise bad("self_contact", "'auto', 'on' or 'off'")
        if self.layer is not None and not (
                isinstance(self.layer, tuple | list) and len(self.layer) == 2
                and all(map(number, self.layer)) and self.layer[0] >= 0 and self.layer[1] > 0):
            raise bad("layer", "(thickness >= 0 m, modulus ratio > 0) or None")
        if self.damping is not None and not (number(self.damping) and self.damping >= 0):
            raise bad("damping", "a finite factor >= 0 or None")

    @property
    def W_ad(self) -> float | None:
        """Adhesion energy σ_max·δ_f/2, J/m²."""
        return None if self.sigma_max is None else self.sigma_max * self.delta_f / 2

    def names(self) -> tuple[str, ...]:
        """The enabled effects, for tables."""
        out = ["viscoelastic" if self.prony else "elastic"]
        if self.sigma_max is not None:
            out.append("adhesion")
        if self._self_contact_on():
            out.append("self-contact")
        if self.layer is not None:
            out.append("layer")
        if self.damping:
            out.append("damping")
        return tuple(out)

    def _self_contact_on(self) -> bool:
        return self.self_contact == "on" or (self.self_contact == "auto"
                                             and self.sigma_max is not None)


def make_scene(*, d_over_R: float = PAPER["d_over_R"], v: float = PAPER["slide_speed"],
               effects: Effects = Effects(),
               level: str = "fast", slide_distance: float = SLIDE_DISTANCE,
               radius: float = PAPER["radius"], shear_modulus: float | None = None,
               substrate_width: float = PAPER["substrate_width"],
               substrate_thickness: float = PAPER["substrate_thickness"],
               hold: float = PAPER["hold"], approach_speed: float = PAPER["approach_speed"],
               name: str = "", tolerance: Mapping | None = None) -> dict:
    """A fem scene (TOML tables as dicts, SI units).

    Parameters
    ----------
    d_over_R : float
        Indentation depth over probe radius.
    v : float
        Slide speed, m/s.
    effects : Effects
        Substrate, interface and the other effects to include.
    level : str
        A level of :data:`LEVELS` (``fast``, ``standard``, ``converged``, ...) or
        ``"auto"``: the cheapest level meeting ``tolerance``; the scene's meta then says
        which level was picked and why (``level_choice``).
    tolerance : mapping, optional
        With ``level="auto"``: ``F_peak`` / ``x_peak`` (relative), ``fold_size`` (m),
        ``fold_outcome`` (bool); see :func:`afmconfocal.simulate.levels.choose_level`.
    shear_modulus : float, optional
        Long-time shear modulus, Pa; default G∞ of the Prony file, else 1.89 kPa.

    Raises
    ------
    ValueError
        An unknown level, d/R outside (0, 1), or a scene fem refuses
        (:class:`fem.problem.spec.SceneError`, naming the table and key).
    """
    choice = None
    if level == "auto":
        if tolerance is None:
            raise ValueError("level 'auto' needs a tolerance, e.g. {'F_peak': 0.05}")
        choice = choose_level(tolerance, source=f"scene {name}".strip())
        level = choice.level
    elif tolerance is not None:
        raise ValueError(f"a tolerance is for level 'auto', not {level!r}")
    if level not in LEVELS:
        raise ValueError(f"unknown accuracy level {level!r}; choose from "
                         f"{', '.join(LEVELS)} or 'auto'")
    if not 0 < d_over_R < 1.0:
        raise ValueError(f"d/R must lie in (0, 1), got {d_over_R}")
    if shear_modulus is None:
        shear_modulus = _g_inf(effects.prony) if effects.prony else PAPER["shear_modulus"]
    lv = LEVELS[level]
    scene: dict = {
        "geometry": {"radius": radius, "substrate_width": substrate_width,
                     "substrate_thickness": substrate_thickness},
        "material": {"shear_modulus": float(shear_modulus)},
        "loading": {"depth": d_over_R * radius, "approach_speed": approach_speed,
                    "hold": hold, "slide_speed": v, "slide_distance": slide_distance},
        "mesh": {"surface_element": lv["surface_element"]},
        "boundary": {"bottom": "fixed", "sides": "roller"},
        "solver": {"rtol": lv["rtol"]},
        "meta": {"name": name, "level": level, "d_over_R": d_over_R, "v_m_per_s": v,
                 "effects": list(effects.names()),
                 "W_ad_J_m2": effects.W_ad, "sigma_max_Pa": effects.sigma_max,
                 "delta_f_m": effects.delta_f if effects.sigma_max is not None else None},
    }
    if choice is not None:
        scene["meta"]["level_choice"] = choice.reason
    if lv.get("mesh_shifts"):  # an ensemble level: one run per shift, stated by the median
        scene["meta"]["ensemble_shifts"] = list(lv["mesh_shifts"])
    if effects.prony:
        scene["material"]["prony"] = str(Path(effects.prony).resolve())
    if effects.sigma_max is not None:
        scene["interface"] = {"sigma_max": float(effects.sigma_max),
                              "delta_f": float(effects.delta_f),
                              "stiffness": float(effects.stiffness),
                              "reversible": bool(effects.reversible)}
    if effects.self_contact in ("on", "off"):
        scene["selfcontact"] = {"enabled": effects.self_contact == "on"}
    if effects.layer is not None:
        scene["layer"] = {"thickness": float(effects.layer[0]),
                          "modulus_ratio": float(effects.layer[1])}
    if effects.damping:
        scene["damping"] = {"factor": float(effects.damping)}
    return check_scene(scene, source=f"scene {name}".strip())


def check_scene(scene: dict, source: str = "scene") -> dict:
    """``scene`` itself, once fem has validated its tables (``meta`` aside).

    Raises
    ------
    fem.problem.spec.SceneError
        Naming ``source``, the table and the key.
    """
    SceneSpec.from_dict({k: v for k, v in scene.items() if k != "meta"}, source=source)
    return scene


def with_level(scene: dict, level: str) -> dict:
    """A copy of ``scene`` at another accuracy level."""
    out = copy.deepcopy(scene)
    lv = LEVELS[level]
    out.setdefault("mesh", {})["surface_element"] = lv["surface_element"]
    out.setdefault("solver", {})["rtol"] = lv["rtol"]
    out.setdefault("meta", {})["level"] = level
    out["meta"].pop("level_choice", None)
    out["meta"].pop("ensemble_shifts", None)
    if lv.get("mesh_shifts"):
        out["meta"]["ensemble_shifts"] = list(lv["mesh_shifts"])
    return check_scene(out, source=f"scene {out['meta'].get('name', '')}".strip())


def _g_inf(prony: str) -> float:
    import json

    try:
        return float(json.loads(Path(prony).read_text())["G_inf_Pa"])
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"{prony}: not a Prony-fit JSON with G_inf_Pa ({exc})") from None


def scene_from_lateral(row: dict, *, effects: Effects = Effects(), level: str = "fast",
                       radius: float | None = None, slide_distance: float | None = None,
                       tolerance: Mapping | None = None) -> dict:
    """The scene an analysed lateral test calls for.

    Parameters
    ----------
    row : dict
        A row of ``curves.csv`` (or ``LateralResult.as_row()`` with ``d_over_R``):
        ``d_over_R`` and ``v_m_per_s`` are used; ``x_peak_m`` sets the slide distance.
    """
    d_over_R = row.get("d_over_R")
    v = row.get("v_m_per_s")
    if d_over_R is None or v is None or not (d_over_R == d_over_R and v == v):
        raise ValueError(f"{row.get('file', 'row')}: needs d_over_R and v_m_per_s")
    if slide_distance is None:
        x_peak = row.get("x_peak_m")
        slide_distance = SLIDE_DISTANCE if x_peak is None or x_peak != x_peak else min(
            30e-6, max(6e-6, 2.5 * float(x_peak)))
    return make_scene(d_over_R=float(d_over_R), v=float(v), effects=effects, level=level,
                      slide_distance=slide_distance, radius=radius or PAPER["radius"],
                      name=Path(str(row.get("file", ""))).name, tolerance=tolerance)


def load_scene_file(path: str | Path) -> dict:
    """A scene from a TOML file (the tables as dicts)."""
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def merge_scene(scene: dict, extra: Mapping, source: str = "[scene]") -> dict:
    """``scene`` with the fem tables of ``extra`` merged in, key by key (pure); the
    result is validated (:func:`check_scene`; errors name ``source``)."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in scene.items()}
    for table, values in extra.items():
        if not isinstance(values, Mapping):
            raise SceneError(f"must be a table of fem keys, got {values!r}", source=source,
                             table=str(table))
        out[table] = {**out.get(table, {}), **values}
    return check_scene(out, source=source)
