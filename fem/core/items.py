"""The item interface: every physical effect of a scene is one item.

A scene is a list of items (substrate, probe contact, later cohesive interface,
self-contact, viscoelastic history, damping). The solver sums their energies,
residual vectors and tangent blocks; an effect that is off is simply not in the list.

:class:`Item` is the base class of every item: it declares each hook the solver calls.
:meth:`Item.pattern` and :meth:`Item.evaluate` are abstract; the others have no-op
defaults (no loading, always admissible, no history, nothing to correct, no adaptive
regularisation, no discontinuous selection to freeze). The solver finds once, when it
builds its model, which items override which hook (:meth:`Item.overrides`) and calls a
hook only on those, so an effect an item does not have costs nothing.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

__all__ = ["HOOKS", "Evaluation", "Item", "LowRank"]


@dataclass
class LowRank:
    """Tangent term ``sum_p k_p v_p v_p^T`` outside the sparse pattern (self-contact):
    ``dofs`` (p, m) global DOF indices, ``values`` (p, m) the vectors ``v_p`` on them,
    ``k`` (p,) the weights in N/m^3 (any sign)."""

    dofs: np.ndarray
    values: np.ndarray
    k: np.ndarray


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
    lowrank : LowRank or None
        Tangent terms outside the pattern, added by the Woodbury identity
        (:class:`fem.solve.lowrank.CoupledModel`; None: none).
    """

    energy: float
    vector: np.ndarray
    matrix: np.ndarray | None = None
    reaction: float = 0.0
    lowrank: LowRank | None = None


class Item(abc.ABC):
    """Base class of a mechanics item (residual/tangent assembly, update, commit).

    Subclasses implement :meth:`pattern` and :meth:`evaluate` and override the hooks of
    the effects they have; the defaults do nothing and cost nothing (the solver skips
    an item's hook that is the default, see :meth:`overrides`).
    """

    @abc.abstractmethod
    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """Row and column DOF indices of every tangent value this item may produce."""

    @abc.abstractmethod
    def evaluate(self, u: np.ndarray, matrix: bool = True) -> Evaluation:
        """Energy, residual and (optionally) tangent at displacement ``u`` (m)."""

    def update(self, time: float) -> None:
        """Set the prescribed loading (e.g. the probe position) for the trial time in s.
        Default: nothing is prescribed."""
        return None  # the no-op default

    def admissible(self, u: np.ndarray) -> bool:
        """Cheap pre-check: False if ``u`` is inadmissible. Checks that need the full
        kinematics (det F <= 0) raise ``FloatingPointError`` in :meth:`evaluate` instead.
        Default: always admissible."""
        return True

    def commit(self, u: np.ndarray) -> None:
        """Accept the converged state as history for the next increment. Default: no
        history."""
        return None  # the no-op default

    def revert(self) -> None:
        """Discard trial state back to the last commit (after a failed increment).
        Default: nothing to discard."""
        return None  # the no-op default

    def correct(self, u: np.ndarray, small_step: bool = False) -> str:
        """Check a converged state (an explicit law's history): ``"ok"``, ``"corrected"``
        (the item changed its history: solve the increment again) or ``"reject"`` (cut
        back); ``small_step`` is True at the solver's smallest increments. Default:
        ``"ok"``, nothing to correct."""
        return "ok"

    def step_error(self) -> float:
        """The error of the state last checked by :meth:`correct` relative to the item's
        tolerance (1 at the tolerance), from which the solver sizes the next increment
        (``SolverOptions.step_control = "error"``). Default: 0.0, no estimate."""
        return 0.0

    def adapt(self, harder: bool) -> None:
        """Adaptive regularisation: stiffen after a failed short increment (``harder``),
        relax after an easy one (``SolverOptions.adapt_below``). Default: none."""
        return None  # the no-op default

    def freeze(self, u: np.ndarray) -> None:
        """Fix discontinuous selections (contact pairs) as at ``u`` until the next commit
        or revert (``SolverOptions.freeze_after``). Default: none to fix."""
        return None  # the no-op default

    @classmethod
    def overrides(cls, hook: str) -> bool:
        """Whether this class implements ``hook`` (one of :data:`HOOKS`) itself rather than
        inheriting the base's no-op."""
        if hook not in HOOKS:
            raise ValueError(f"{hook!r} is not an optional item hook (one of {HOOKS})")
        return getattr(cls, hook) is not getattr(Item, hook)


#: The hooks with no-op defaults, which the solver calls only on items that override them.
HOOKS = ("update", "admissible", "commit", "revert", "correct", "step_error", "adapt",
         "freeze")
