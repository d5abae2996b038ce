"""The item interface: every physical effect of a scene is one item.

A scene is a list of items (substrate, probe contact, later cohesive interface,
self-contact, viscoelastic history, damping). The solver sums their energies,
residual vectors and tangent blocks; an effect that is off is simply not in the list.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Evaluation", "Item"]


@dataclass
class Evaluation:
    """Contribution of one item at a trial state.

    Attributes
    ----------
    energy : float
        Incremental potential in J/m (per unit thickness).
    vector : (n_dofs,) ndarray
        Residual contribution ``dPi/du`` in N/m.
    matrix : ndarray or None
        Tangent values in the order of the item's :meth:`Item.pattern`.
    reaction : float
        Magnitude of the force on prescribed external bodies (e.g. the probe) in N/m;
        it enters the force scale of the convergence check.
    """

    energy: float
    vector: np.ndarray
    matrix: np.ndarray | None = None
    reaction: float = 0.0


@runtime_checkable
class Item(Protocol):
    """Protocol of a mechanics item (residual/tangent assembly, update, commit)."""

    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """Row and column DOF indices of every tangent value this item may produce."""
        ...

    def update(self, time: float) -> None:
        """Set the prescribed loading (e.g. the probe position) for the trial time in s."""
        ...

    def evaluate(self, u: np.ndarray, matrix: bool = True) -> Evaluation:
        """Energy, residual and (optionally) tangent at displacement ``u`` (m)."""
        ...

    def admissible(self, u: np.ndarray) -> bool:
        """Cheap pre-check: False if ``u`` is inadmissible. Checks that need the full
        kinematics (det F <= 0) raise ``FloatingPointError`` in :meth:`evaluate` instead."""
        ...

    def commit(self, u: np.ndarray) -> None:
        """Accept the converged state as history for the next increment."""
        ...

    def revert(self) -> None:
        """Discard trial state back to the last commit (after a failed increment)."""
        ...
