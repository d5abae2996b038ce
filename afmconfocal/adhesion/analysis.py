"""Normal adhesion of one approach/retract curve: pull-off, W_ad, JKR moduli, work of separation.

Steps (SI units): drop non-finite points; fit the baseline line (force vs
measured height) on the far part of the approach and subtract it from both
segments (tilt correction, :mod:`~afmconfocal.adhesion.baseline`); find the
contact on the approach; on the retract, the pull-off F_ad = −min F (minimum
of a quartic through the smoothed minimum), detachment, the last zero-force
crossing, the two-point JKR modulus, a full JKR fit of the branch from the
maximum load to the pull-off, and the work of separation on the tip axis
z = h + F/k.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from afmconfocal.adhesion import jkr
from afmconfocal.adhesion.baseline import correct_force_slope
from afmconfocal.adhesion.contact import approach_contact, tip_position
from afmconfocal.adhesion.fit import fit_jkr_retract
from afmconfocal.adhesion.retract import find_pull_off, work_of_separation, zero_force_height

__all__ = ["AdhesionResult", "AdhesionError", "analyse_adhesion_arrays", "FLAGS"]

#: Flags a result can carry, with their meaning.
FLAGS = {
    "nan_removed": "non-finite points were dropped from a segment",
    "no_contact": "the approach force never rises above the baseline band",
    "no_adhesion": "the retract force never drops below the baseline band",
    "pull_off_not_reached": "still attached at the end of the retract range; W_ad is a lower bound",
    "short_baseline": "fewer than 20 non-contact approach points; offset-only baseline",
    "no_zero_crossing": "the retract force does not cross zero before the pull-off",
    "fit_failed": "the full JKR fit did not converge or had too few points",
    "not_jkr_regime": "model='jkr' but the Maugis parameter is below 5",
}


class AdhesionError(ValueError):
    """Input that cannot be analysed (missing segment, channel or calibration)."""


@dataclass(frozen=True)
class AdhesionResult:
    """Normal-adhesion results of one curve (SI units; NaN where not measurable).

    Attributes
    ----------
    pull_off_force_N : float
        F_ad, positive, N (minimum of a quartic fitted around the retract minimum).
    pull_off_force_raw_N : float
        −min of the baseline-corrected retract force, N.
    W_ad_J_m2 : float
        Work of adhesion from F_ad with ``model``, J/m².
    W_ad_is_lower_bound : bool
        True when the pull-off was not reached.
    model : str
        ``jkr`` (F_ad = 1.5πWR), ``jkr_displacement`` (5/6) or ``dmt`` (2).
    E_star_two_point_Pa, E_star_fit_Pa : float
        Reduced modulus from the two-point method and from the full JKR fit, Pa.
    youngs_modulus_two_point_Pa : float
        E = E*(1 − ν²) of the sample (rigid sphere), Pa.
    W_fit_J_m2 : float
        Work of adhesion from the full JKR fit, J/m².
    surface_fit_m, fit_rms_m : float
        Fitted surface tip position and RMS residual of the fit, m.
    delta_delta_m : float
        Tip travel between the zero-force and pull-off points, m.
    zero_force_tip_m, pull_off_tip_m : float
        Tip positions of those points, m.
    work_of_separation_J : float
        −∫F dz below zero force, from the last zero crossing to detachment, J.
    contact_point_m : float
        Tip position of the contact point on the approach, m.
    max_force_N : float
        Maximum baseline-corrected approach force, N.
    tabor, maugis_lambda : float
        μ_T and λ = 1.16 μ_T (with the two-point E*, else the fit).
    regime : str
        ``JKR``, ``Maugis-Dugdale``, ``DMT`` or ``unknown``.
    baseline_slope_N_m, baseline_noise_N, retract_offset_N : float
        Baseline tilt (N/m), its noise (N), and the extra offset of the retract
        baseline measured on the detached far tail (drag, drift) and removed (N).
    radius_m, spring_constant_N_m, z0_m, poisson_ratio : float
        Inputs.
    height_channel : str
        Height channel used (``""`` for plain arrays).
    flags : tuple of str
        Keys of :data:`FLAGS`.
    """

    pull_off_force_N: float
    pull_off_force_raw_N: float
    W_ad_J_m2: float
    W_ad_is_lower_bound: bool
    model: str
    E_star_two_point_Pa: float
    youngs_modulus_two_point_Pa: float
    E_star_fit_Pa: float
    W_fit_J_m2: float
    surface_fit_m: float
    fit_rms_m: float
    delta_delta_m: float
    zero_force_tip_m: float
    pull_off_tip_m: float
    work_of_separation_J: float
    contact_point_m: float
    max_force_N: float
    tabor: float
    maugis_lambda: float
    regime: str
    baseline_slope_N_m: float
    baseline_noise_N: float
    retract_offset_N: float
    radius_m: float
    spring_constant_N_m: float
    z0_m: float
    poisson_ratio: float
    height_channel: str = ""
    flags: tuple[str, ...] = ()

    def as_row(self) -> dict[str, object]:
        """A flat CSV row with unit-suffixed keys.

        ``E_star_Pa`` is the two-point value (the fit is ``E_star_fit_Pa``);
        ``F_pull_off_N`` is ``pull_off_force_N``; ``flags`` is ``;``-joined.
        """
        d = asdict(self)
        row: dict[str, object] = {
            "F_pull_off_N": d.pop("pull_off_force_N"),
            "W_ad_J_m2": d.pop("W_ad_J_m2"),
            "W_ad_is_lower_bound": d.pop("W_ad_is_lower_bound"),
            "E_star_Pa": d.pop("E_star_two_point_Pa"),
        }
        row.update(d)
        row["flags"] = ";".join(self.flags)
        return row


def _clean(h, f, what: str, names: tuple[str, str], flags: list[str]):
    h = np.asarray(h, dtype=float).ravel()
    f = np.asarray(f, dtype=float).ravel()
    if h.size != f.size:
        raise AdhesionError(f"{what}: channel {names[0]!r} has {h.size} points, "
                            f"{names[1]!r} has {f.size}")
    for arr, name in ((h, names[0]), (f, names[1])):
        if arr.size and not np.isfinite(arr).any():
            raise AdhesionError(f"{what}: channel {name!r} has no finite values")
    ok = np.isfinite(h) & np.isfinite(f)
    if not ok.all():
        flags.append("nan_removed")
    if ok.sum() < 10:
        raise AdhesionError(f"{what}: fewer than 10 finite points in channels "
                            f"{names[0]!r}/{names[1]!r}")
    return h[ok], f[ok]


def analyse_adhesion_arrays(approach_height_m, approach_force_N, retract_height_m,
                            retract_force_N, *, spring_constant: float, radius: float,
                            model: str = "jkr", z0: float = 0.3e-9, poisson_ratio: float = 0.5,
                            threshold_sigma: float = 5.0, height_channel: str = "",
                            force_channel: str = "vDeflection") -> AdhesionResult:
    """Normal adhesion from plain arrays (approach ordered far → near, retract near → far).

    Parameters
    ----------
    approach_height_m, approach_force_N : array
        Measured height (m, decreasing towards the sample) and force (N) of the approach.
    retract_height_m, retract_force_N : array
        The same for the retract.
    spring_constant : float
        Cantilever spring constant, N/m.
    radius : float
        Probe radius R, m.
    model : {"jkr", "jkr_displacement", "dmt"}
        Pull-off → W_ad conversion (F_ad = 1.5, 5/6 or 2 × πWR).
    z0 : float
        Equilibrium separation for the Tabor parameter, m.
    poisson_ratio : float
        Sample Poisson ratio for E = E*(1 − ν²).
    threshold_sigma : float
        Baseline band half-width in units of the baseline noise.
    height_channel, force_channel : str
        Channel names, for messages and the result.

    Returns
    -------
    AdhesionResult

    Raises
    ------
    AdhesionError
        Missing or non-positive spring constant or radius, unknown model, or a
        segment with fewer than 10 finite points.
    """
    if not (spring_constant and np.isfinite(spring_constant) and spring_constant > 0):
        raise AdhesionError(f"spring constant missing or not positive: {spring_constant!r} "
                            "(supply spring_constant=K in N/m)")
    if not (radius and radius > 0):
        raise AdhesionError(f"probe radius must be positive, got {radius!r} m")
    if model not in jkr.PULL_OFF_COEFFICIENTS:
        raise AdhesionError(f"unknown model {model!r}; known: "
                            f"{', '.join(jkr.PULL_OFF_COEFFICIENTS)}")
    k = float(spring_constant)
    flags: list[str] = []
    names = (height_channel or "height", force_channel)
    ha, fa = _clean(approach_height_m, approach_force_N, "approach", names, flags)
    hr, fr = _clean(retract_height_m, retract_force_N, "retract", names, flags)
    flags = sorted(set(flags))
    nan = float("nan")
    vals: dict[str, object] = dict(
        pull_off_force_N=nan, pull_off_force_raw_N=nan, W_ad_J_m2=nan,
        W_ad_is_lower_bound=False, model=model, E_star_two_point_Pa=nan,
        youngs_modulus_two_point_Pa=nan, E_star_fit_Pa=nan, W_fit_J_m2=nan,
        surface_fit_m=nan, fit_rms_m=nan, delta_delta_m=nan, zero_force_tip_m=nan,
        pull_off_tip_m=nan, work_of_separation_J=nan, contact_point_m=nan, max_force_N=nan,
        tabor=nan, maugis_lambda=nan, regime="unknown", baseline_slope_N_m=nan,
        baseline_noise_N=nan, retract_offset_N=0.0, radius_m=float(radius),
        spring_constant_N_m=k, z0_m=float(z0), poisson_ratio=float(poisson_ratio),
        height_channel=height_channel)

    # baseline and contact point of the approach (two passes, :func:`approach_contact`)
    ac = approach_contact(ha, fa, threshold_sigma=threshold_sigma)
    if ac.short_baseline:
        flags.append("short_baseline")
    base, noise, thr, fa_c, ic = ac.baseline, ac.noise_N, ac.threshold_N, ac.force_N, ac.index
    vals.update(baseline_slope_N_m=base.slope_N_per_m, baseline_noise_N=noise,
                max_force_N=float(fa_c.max()))
    if ic is None:
        flags.append("no_contact")
        return AdhesionResult(**vals, flags=tuple(flags))  # type: ignore[arg-type]
    i0 = max(ic - 1, 0)  # last baseline point before the contact (or the jump-in)
    vals["contact_point_m"] = float(tip_position(ha[i0], fa_c[i0], k))

    fr_c = correct_force_slope(hr, fr, base)
    po = find_pull_off(hr, fr_c, threshold_N=thr)
    if po.detached and po.force_raw_N > thr and po.tail_offset_N != 0.0:
        # retract baseline shifted (drag, drift): re-centre on the detached far tail
        fr_c = fr_c - po.tail_offset_N
        vals["retract_offset_N"] = po.tail_offset_N
        po = find_pull_off(hr, fr_c, threshold_N=thr)
    zr = tip_position(hr, fr_c, k)
    f_ad = po.force_N
    vals.update(pull_off_force_N=f_ad, pull_off_force_raw_N=po.force_raw_N,
                pull_off_tip_m=float(po.height_m - f_ad / k))
    if po.force_raw_N <= thr:
        flags.append("no_adhesion")
    if not po.detached:
        flags.append("pull_off_not_reached")
        vals["W_ad_is_lower_bound"] = True
    vals["W_ad_J_m2"] = jkr.work_of_adhesion(f_ad, R=radius, model=model)

    zc = zero_force_height(hr, fr_c, end=po.index, band_N=0.1 * f_ad)
    stop = po.last_attached_index
    if zc is None:
        flags.append("no_zero_crossing")
    else:
        h0, j = zc
        vals["zero_force_tip_m"] = h0
        vals["work_of_separation_J"] = work_of_separation(zr, fr_c, start_tip_m=h0, start=j,
                                                          stop=stop)
        if po.detached and "no_adhesion" not in flags:
            dd = float(vals["pull_off_tip_m"]) - h0  # type: ignore[operator]
            vals["delta_delta_m"] = dd
            e2 = jkr.two_point_modulus(f_ad, dd, R=radius)
            vals["E_star_two_point_Pa"] = e2
            vals["youngs_modulus_two_point_Pa"] = e2 * (1 - poisson_ratio**2)
    _fit(vals, zr[: po.index + 1], fr_c[: po.index + 1], radius, flags)

    e_ref = vals["E_star_two_point_Pa"]
    if not np.isfinite(e_ref):  # type: ignore[arg-type]
        e_ref = vals["E_star_fit_Pa"]
    w_ref = float(vals["W_ad_J_m2"])  # type: ignore[arg-type]
    if np.isfinite(e_ref) and w_ref > 0:  # type: ignore[arg-type]
        mu = jkr.tabor_parameter(R=radius, W=w_ref, E_star=float(e_ref), z0=z0)  # type: ignore
        lam = jkr.maugis_lambda(mu)
        vals.update(tabor=mu, maugis_lambda=lam, regime=jkr.adhesion_regime(lam))
        if model == "jkr" and lam < 5:
            flags.append("not_jkr_regime")
    return AdhesionResult(**vals, flags=tuple(flags))  # type: ignore[arg-type]


def _fit(vals: dict, z: np.ndarray, f: np.ndarray, radius: float, flags: list[str]) -> None:
    """Full JKR fit of the branch from the maximum load to the pull-off (in place)."""
    i_max = int(np.argmax(f)) if f.size else 0
    z, f = z[i_max:], f[i_max:]
    if f.size < 10 or "no_adhesion" in flags or not np.isfinite(vals["zero_force_tip_m"]):
        flags.append("fit_failed")
        return
    e0 = vals["E_star_two_point_Pa"]
    w0 = vals["W_ad_J_m2"]
    if not np.isfinite(e0) or e0 <= 0:
        e0 = 1e5
    d0 = jkr.zero_load_indentation(R=radius, E_star=e0, W=w0)
    res = fit_jkr_retract(z, f, radius=radius, E_star0=e0, W0=w0,
                          surface0=vals["zero_force_tip_m"] + d0)
    if not res.success or not np.isfinite(res.E_star_Pa):
        flags.append("fit_failed")
        return
    vals.update(E_star_fit_Pa=res.E_star_Pa, W_fit_J_m2=res.W_J_m2,
                surface_fit_m=res.surface_m, fit_rms_m=res.rms_m)
