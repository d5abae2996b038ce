"""The settings of an interface fit: one frozen record, every default in one place.

A pipeline's ``[fit_interface]`` table (or ``afmconfocal fit-interface`` options) becomes a
:class:`FitConfig` once, at the edge, by :func:`fit_config`; unknown keys and bad values
raise :class:`fem.problem.spec.SceneError` naming the file, the table and the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields

from fem.problem.spec import Rule, SceneError, check_keys, check_tables

__all__ = ["FitConfig", "fit_config", "FIT_RULES", "TERMS", "MODEL_ERROR", "default_model_error"]

#: The misfit's terms (see :mod:`afmconfocal.fit.objective`).
TERMS = ("curve", "peak", "x_peak", "fold", "W_ad")
#: Measured relative model errors of a simulated force by accuracy level (``fast``: F_peak
#: scatters by ±3–4 % between neighbouring interfaces on its 1 µm mesh, and 0.06 fitted
#: within 1.1 %, docs/notes/fit-interface.md). Other levels: :func:`default_model_error`.
MODEL_ERROR = {"fast": 0.06}
#: The model error where neither :data:`MODEL_ERROR` nor the level's table has one.
MODEL_ERROR_FLOOR = 0.03


def default_model_error(level: str) -> float:
    """The default relative model error of a level's simulated forces: :data:`MODEL_ERROR`,
    else the level's measured F_peak spread over mesh shifts (``levels.json``: how much
    F_peak moves with where the nodes lie, e.g. ``fine`` 0.050), at least
    :data:`MODEL_ERROR_FLOOR`."""
    if level in MODEL_ERROR:
        return MODEL_ERROR[level]
    from afmconfocal.simulate.levels import levels

    lv = levels().get(level)
    spread = lv.spread.get("F_peak") if lv is not None else None
    return max(float(spread), MODEL_ERROR_FLOOR) if spread else MODEL_ERROR_FLOOR


@dataclass(frozen=True)
class FitConfig:
    """How to fit (σ_max, δ_f) of the cohesive interface to the measurement (SI units).

    Attributes
    ----------
    level : str
        Accuracy level passed to the scene maker (a name of its levels table).
    budget : int
        Simulations (scenes) at most; each interface evaluated costs one scene per test.
    initial : int or None
        Interfaces of the space-filling start (scrambled Halton); default about a third
        of the interfaces the budget allows, at least 5.
    batch : int
        Interfaces proposed per step of the sequential design (simulated together; the
        sequence of proposals depends on it, not on ``jobs``).
    jobs : int
        Worker processes for the scenes.
    seed : int
        Seed of the design and of the candidate sampling (a rerun proposes the same points).
    sigma_max : (float, float)
        Search range of σ_max, Pa (searched in log σ_max).
    delta_f : (float, float)
        Search range of δ_f, m (searched in log δ_f).
    confidence : float
        Confidence of the reported region: misfit ≤ minimum + χ²(confidence, 2).
    scale_region : bool
        Widen the region by the misfit per degree of freedom when it exceeds 1 (the
        residuals larger than their stated uncertainties: the model errors were
        underestimated, e.g. a coarse mesh's scatter of F_peak).
    model_error : float or None
        Relative model error of a simulated force (of F_peak), added in quadrature to the
        measured noise; default :func:`default_model_error` of the level (``fast``: 0.06,
        the scatter of F_peak between neighbouring interfaces on its 1 µm mesh; else the
        level's F_peak spread over mesh shifts, ``fine`` 0.050; at least 0.03).
    x_peak_sigma : float
        Uncertainty of x_peak, m (the analysis' and the mesh's), besides 5 % of x_peak.
    fold_size_sigma : float
        The simulation's uncertainty of the fold size at the peak, m: its mesh-shift spread.
    fold_size_error : float
        The confocal analysis' error of a fold size, m (docs/notes/virtual.md: 2.4–2.6 µm
        median on fem-rendered stacks); in quadrature with ``fold_size_sigma``.
    fold_penalty : float
        Misfit of a fold outcome (fold or none at the peak) that the simulation does not
        reproduce (4: as a 2σ residual; the confocal fold detector has false positives).
    W_ad_error : float
        Relative uncertainty of the pull-off W_ad.
    weights : dict
        Weight of each term (:data:`TERMS`; 0 leaves a term out).
    scene : dict
        fem tables merged into every scene (e.g. the substrate size, the solver).
    simulator : str
        ``fem``, or ``standin`` (the cheap analytic stand-in, :mod:`.standin`, for tests and
        demonstrations).
    max_points : int
        F_L(x) is binned into at most this many points up to the peak.
    """

    level: str = "fast"
    budget: int = 40
    initial: int | None = None
    batch: int = 2
    jobs: int = 1
    seed: int = 0
    sigma_max: tuple[float, float] = (1e3, 20e3)
    delta_f: tuple[float, float] = (0.5e-6, 5e-6)
    confidence: float = 0.95
    scale_region: bool = True
    model_error: float | None = None
    x_peak_sigma: float = 0.3e-6
    fold_size_sigma: float = 1e-6
    fold_size_error: float = 2.5e-6
    fold_penalty: float = 4.0
    W_ad_error: float = 0.05
    weights: dict = field(default_factory=lambda: dict.fromkeys(TERMS, 1.0))
    scene: dict = field(default_factory=dict)
    simulator: str = "fem"
    max_points: int = 100

    def __post_init__(self) -> None:
        for key in ("sigma_max", "delta_f"):
            lo, hi = getattr(self, key)
            if not 0 < lo < hi:
                raise SceneError(f"must be [low, high] with 0 < low < high, not {[lo, hi]}",
                                 source="FitConfig", table="fit_interface", key=key)
        object.__setattr__(self, "weights", {**dict.fromkeys(TERMS, 1.0), **self.weights})
        if self.model_error is None:
            object.__setattr__(self, "model_error", default_model_error(self.level))

    @property
    def n_initial(self) -> int:
        """Interfaces of the space-filling start for ``n`` interfaces in the budget."""
        return self.initial if self.initial is not None else max(5, self.budget // 6)

    def to_dict(self) -> dict:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in fields(self)}


#: What each key of ``[fit_interface]`` accepts (the ``scene`` and ``weights`` tables aside).
FIT_RULES: dict[str, Rule] = {
    "level": Rule("str"), "budget": Rule("int", ge=1), "initial": Rule("int", ge=2),
    "batch": Rule("int", ge=1), "jobs": Rule("int", ge=1), "seed": Rule("int", ge=0),
    "sigma_max": Rule("pair"), "delta_f": Rule("pair"),
    "confidence": Rule("float", gt=0, lt=1), "scale_region": Rule("bool"),
    "model_error": Rule("float", ge=0),
    "x_peak_sigma": Rule("float", gt=0), "fold_size_sigma": Rule("float", gt=0),
    "fold_size_error": Rule("float", ge=0),
    "fold_penalty": Rule("float", ge=0), "W_ad_error": Rule("float", gt=0),
    "simulator": Rule("str", choices=("fem", "standin")), "max_points": Rule("int", ge=5),
}


def fit_config(table: Mapping, *, source: str = "[fit_interface]", **override) -> FitConfig:
    """A :class:`FitConfig` from a ``[fit_interface]`` table (then ``override``, None
    values ignored).

    Raises
    ------
    fem.problem.spec.SceneError
        An unknown key (with the nearest valid one), a bad value, an unknown weight or a
        bad fem table in ``scene``; naming ``source``, the table and the key.
    """
    if not isinstance(table, Mapping):
        raise SceneError(f"must be a table, not {table!r}", source=source,
                         table="fit_interface")
    plain = {k: v for k, v in table.items() if k not in ("scene", "weights")}
    values = check_keys(plain, {**FIT_RULES, "scene": Rule("str"), "weights": Rule("str")},
                        source=source, table="fit_interface")
    if "weights" in table:
        w = check_keys(table["weights"], dict.fromkeys(TERMS, Rule("float", ge=0)),
                       source=source, table="fit_interface.weights")
        values["weights"] = {k: float(v) for k, v in w.items()}
    if "scene" in table:
        check_tables(table["scene"], source=source, prefix="fit_interface.scene.")
        values["scene"] = {k: dict(v) for k, v in table["scene"].items()}
    for key in ("sigma_max", "delta_f"):
        if key in values:
            values[key] = tuple(float(x) for x in values[key])
    values.update({k: v for k, v in override.items() if v is not None})
    try:
        return FitConfig(**values)
    except SceneError as exc:
        raise SceneError(exc.reason, source=source, table="fit_interface", key=exc.key
                         ) from None
