"""Prony-series model functions: G(t), G'(ω), G''(ω) and their design matrices.

A Prony series (generalised Maxwell model) is

.. math::

    G(t) = G_\\infty + \\sum_i G_i e^{-t/\\tau_i},\\qquad
    G'(\\omega) = G_\\infty + \\sum_i G_i \\frac{x_i^2}{1 + x_i^2},\\qquad
    G''(\\omega) = \\sum_i G_i \\frac{x_i}{1 + x_i^2},

with :math:`x_i = \\omega\\tau_i`. The instantaneous modulus is
:math:`G_0 = G_\\infty + \\sum_i G_i` and the Abaqus relative moduli are
:math:`g_i = G_i / G_0`. Everything is SI: Pa, s, rad/s.

The kernels are evaluated as ``1/(1 + x**-2)`` and ``1/(x + 1/x)`` so that
they stay finite for ``x`` between 1e-300 and 1e300.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PronySeries",
    "SYLGARD60",
    "storage_kernel",
    "loss_kernel",
    "relaxation_kernel",
    "design_matrix",
    "dlntau_design_matrix",
]

FloatArray = NDArray[np.float64]


def storage_kernel(x: ArrayLike) -> FloatArray:
    """Storage kernel ``x²/(1 + x²)``, evaluated stably as ``1/(1 + x⁻²)``."""
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore", over="ignore"):
        return 1.0 / (1.0 + 1.0 / (x * x))


def loss_kernel(x: ArrayLike) -> FloatArray:
    """Loss kernel ``x/(1 + x²)``, evaluated stably as ``1/(x + 1/x)``."""
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore", over="ignore"):
        return 1.0 / (x + 1.0 / x)


def relaxation_kernel(t_over_tau: ArrayLike) -> FloatArray:
    """Relaxation kernel ``exp(-t/τ)``."""
    return np.exp(-np.asarray(t_over_tau, dtype=float))


def design_matrix(
    tau_s: ArrayLike,
    *,
    omega_rad_s: ArrayLike | None = None,
    t_s: ArrayLike | None = None,
    plateau: bool = True,
) -> FloatArray:
    """Linear design matrix of a Prony series for fixed relaxation times.

    Parameters
    ----------
    tau_s : array_like, shape (M,)
        Relaxation times (s).
    omega_rad_s : array_like, shape (n,), optional
        Angular frequencies (rad/s). The matrix then has ``2n`` rows: the ``n``
        storage rows followed by the ``n`` loss rows.
    t_s : array_like, shape (n,), optional
        Times (s) for relaxation data (``n`` rows). Exactly one of
        ``omega_rad_s`` and ``t_s`` must be given.
    plateau : bool
        Include the leading column of ones (storage) / zeros (loss) for G∞.

    Returns
    -------
    ndarray, shape (rows, M + plateau)
        ``A`` such that ``A @ [G_inf, G_1, ..., G_M]`` is the model.
    """
    tau = np.atleast_1d(np.asarray(tau_s, dtype=float))
    if (omega_rad_s is None) == (t_s is None):
        raise ValueError("give exactly one of omega_rad_s and t_s")
    if omega_rad_s is not None:
        w = np.asarray(omega_rad_s, dtype=float)
        x = np.outer(w, tau)
        body = np.vstack([storage_kernel(x), loss_kernel(x)])
        first = np.concatenate([np.ones(w.size), np.zeros(w.size)])
    else:
        t = np.asarray(t_s, dtype=float)
        body = relaxation_kernel(np.outer(t, 1.0 / tau))
        first = np.ones(t.size)
    if plateau:
        return np.column_stack([first, body])
    return body


def dlntau_design_matrix(
    tau_s: ArrayLike,
    *,
    omega_rad_s: ArrayLike | None = None,
    t_s: ArrayLike | None = None,
) -> FloatArray:
    """Derivative of each mode column of :func:`design_matrix` with respect to ``ln τ``.

    Same rows as :func:`design_matrix`, ``M`` columns (no plateau column).
    """
    tau = np.atleast_1d(np.asarray(tau_s, dtype=float))
    if omega_rad_s is not None:
        x = np.outer(np.asarray(omega_rad_s, dtype=float), tau)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            s = storage_kernel(x)
            ds = 2.0 * s * (1.0 - s)  # 2x²/(1+x²)²
            lk = loss_kernel(x)
            dl = lk * (1.0 - 2.0 * s)  # x(1-x²)/(1+x²)²
        return np.nan_to_num(np.vstack([ds, dl]))
    if t_s is None:
        raise ValueError("give one of omega_rad_s and t_s")
    u = np.outer(np.asarray(t_s, dtype=float), 1.0 / tau)
    return u * np.exp(-u)


@dataclass(frozen=True)
class PronySeries:
    """A Prony series in SI units.

    Attributes
    ----------
    G_inf_Pa : float
        Long-term (equilibrium) modulus G∞ in Pa; 0 for a liquid.
    G_Pa : ndarray, shape (N,)
        Mode moduli Gᵢ in Pa, sorted by relaxation time.
    tau_s : ndarray, shape (N,)
        Relaxation times τᵢ in s, ascending.
    """

    G_inf_Pa: float
    G_Pa: FloatArray = field(default_factory=lambda: np.zeros(0))
    tau_s: FloatArray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        G = np.atleast_1d(np.asarray(self.G_Pa, dtype=float))
        tau = np.atleast_1d(np.asarray(self.tau_s, dtype=float))
        if G.shape != tau.shape:
            raise ValueError(f"G_Pa {G.shape} and tau_s {tau.shape} differ in shape")
        if np.any(tau <= 0) or not np.all(np.isfinite(tau)):
            raise ValueError("relaxation times must be finite and positive")
        order = np.argsort(tau)
        object.__setattr__(self, "G_Pa", G[order])
        object.__setattr__(self, "tau_s", tau[order])
        object.__setattr__(self, "G_inf_Pa", float(self.G_inf_Pa))

    @property
    def n_modes(self) -> int:
        """Number of modes N."""
        return int(self.tau_s.size)

    @property
    def G0_Pa(self) -> float:
        """Instantaneous modulus G₀ = G∞ + ΣGᵢ (Pa)."""
        return float(self.G_inf_Pa + self.G_Pa.sum())

    @property
    def g_rel(self) -> FloatArray:
        """Abaqus relative moduli gᵢ = Gᵢ/G₀."""
        g0 = self.G0_Pa
        return self.G_Pa / g0 if g0 > 0 else np.zeros_like(self.G_Pa)

    @property
    def coefficients(self) -> FloatArray:
        """``[G_inf, G_1, ..., G_N]`` (Pa), matching :func:`design_matrix`."""
        return np.concatenate([[self.G_inf_Pa], self.G_Pa])

    def relaxation(self, t_s: ArrayLike) -> FloatArray:
        """Relaxation modulus G(t) in Pa at times ``t_s`` (s)."""
        t = np.asarray(t_s, dtype=float)
        return self.G_inf_Pa + relaxation_kernel(np.multiply.outer(t, 1.0 / self.tau_s)) @ self.G_Pa

    def storage(self, omega_rad_s: ArrayLike) -> FloatArray:
        """Storage modulus G'(ω) in Pa at angular frequencies ``omega_rad_s``."""
        x = np.multiply.outer(np.asarray(omega_rad_s, dtype=float), self.tau_s)
        return self.G_inf_Pa + storage_kernel(x) @ self.G_Pa

    def loss(self, omega_rad_s: ArrayLike) -> FloatArray:
        """Loss modulus G''(ω) in Pa at angular frequencies ``omega_rad_s``."""
        x = np.multiply.outer(np.asarray(omega_rad_s, dtype=float), self.tau_s)
        return loss_kernel(x) @ self.G_Pa


#: The published 60:1 Sylgard 184 series (paper, Supplementary Note 2 and Table 1).
SYLGARD60 = PronySeries(
    G_inf_Pa=1890.0,
    G_Pa=np.array([31300.0, 1207.0, 2650.0, 617.0, 324.0, 200.0]),
    tau_s=np.array([0.0021, 0.1264, 0.249, 0.7953, 8.07, 222.0]),
)
