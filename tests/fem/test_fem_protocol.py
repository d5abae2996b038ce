"""The item and linear-solver interfaces: every hook the solver calls is declared on a base
class (:class:`fem.core.items.Item`, :class:`fem.solve.linsolve.LinearBackend`), every
physics item subclasses it, and the solver calls hooks directly (no ``hasattr``/``getattr``
probes) and only on the items that override them."""

from __future__ import annotations

import ast
import importlib
import inspect
from pathlib import Path

import numpy as np
import pytest

from fem.core.items import HOOKS, Evaluation, Item
from fem.solve.linsolve import LinearBackend, LinearSolver
from fem.solve.solver import Model, SolverOptions, newton

FEM = Path(__file__).resolve().parents[2] / "fem"


def _probes(path: Path) -> list[tuple[int, str]]:
    """(line, source) of the ``hasattr``/``getattr`` calls in a module, except lookups of a
    ctypes library's symbols (``getattr(dll, ...)``, a library is no fem object)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id in ("hasattr", "getattr")):
            first = node.args[0] if node.args else None
            if isinstance(first, ast.Name) and first.id == "dll":
                continue
            out.append((node.lineno, ast.unparse(node)))
    return out


def test_fem_solver_code_calls_hooks_without_probing():
    """No module of fem.solve asks an item, an evaluation, a model or a linear solver
    whether it has an attribute: the interfaces declare them."""
    modules = sorted((FEM / "solve").glob("*.py"))
    assert len(modules) >= 5
    found = {p.name: _probes(p) for p in modules}
    assert {k: v for k, v in found.items() if v} == {}
    # the check itself sees a probe
    assert _probes(FEM / "problem" / "spec.py")


def _physics_classes() -> list[type]:
    out = []
    for p in sorted((FEM / "physics").glob("*.py")):
        mod = importlib.import_module(f"fem.physics.{p.stem}")
        out += [c for _, c in inspect.getmembers(mod, inspect.isclass)
                if c.__module__ == mod.__name__]
    return out


def test_fem_every_physics_item_subclasses_item():
    """Every class of fem.physics with the item methods (``pattern`` and ``evaluate`` with
    ``u`` and ``matrix``) is an :class:`Item`, and no item leaves a hook abstract."""
    items = [c for c in _physics_classes() if callable(getattr(c, "pattern", None))
             and "matrix" in inspect.signature(getattr(c, "evaluate", lambda: 0)).parameters]
    names = {c.__name__ for c in items}
    assert {"NearlyIncompressibleSolid", "ReducedIntegrationSolid", "StiffLayer",
            "PronyOverstress", "RigidCircleContact", "CohesiveInterface", "SelfContact",
            "ViscousDamping"} <= names
    not_items = [c.__name__ for c in items if not issubclass(c, Item)]
    assert not_items == []
    assert [c.__name__ for c in items if inspect.isabstract(c)] == []


def test_fem_item_hooks_found_once_per_item():
    """The solver's optional hooks are the overridden ones only: the cohesive law corrects,
    the damping adapts, the self-contact freezes; the layer (history-free, unloaded)
    has none but its two abstract methods."""
    from fem.physics.cohesive import CohesiveInterface
    from fem.physics.contact import RigidCircleContact
    from fem.physics.damping import ViscousDamping
    from fem.physics.layer import StiffLayer
    from fem.physics.selfcontact import SelfContact
    from fem.physics.solid import NearlyIncompressibleSolid

    assert {h for h in HOOKS if CohesiveInterface.overrides(h)} == {"update", "commit",
                                                                     "revert", "correct",
                                                                     "step_error"}
    assert {h for h in HOOKS if ViscousDamping.overrides(h)} == {"update", "commit", "adapt"}
    assert {h for h in HOOKS if SelfContact.overrides(h)} == {"commit", "revert", "freeze"}
    assert {h for h in HOOKS if RigidCircleContact.overrides(h)} == {"update", "commit"}
    assert {h for h in HOOKS if NearlyIncompressibleSolid.overrides(h)} == {"commit", "revert"}
    assert {h for h in HOOKS if StiffLayer.overrides(h)} == set()
    with pytest.raises(ValueError, match="evaluate"):
        StiffLayer.overrides("evaluate")


class Spring(Item):
    """One DOF on a linear spring ``k (u - a)^2 / 2`` (J/m), ``a`` = the time in s; counts
    the calls of the hooks it overrides."""

    def __init__(self, k=2.0):
        self.k, self.a, self.calls = k, 0.0, []

    def pattern(self):
        return np.array([0]), np.array([0])

    def evaluate(self, u, matrix=True):
        d = u[0] - self.a
        return Evaluation(0.5 * self.k * d * d, np.array([self.k * d]),
                          np.array([self.k]) if matrix else None)


class LoadedSpring(Spring):
    def update(self, time):
        self.a = time

    def correct(self, u, small_step=False):
        self.calls.append("correct")
        return "reject" if u[0] > 1.5 else "ok"

    def freeze(self, u):
        self.calls.append("freeze")


def test_fem_model_calls_overridden_hooks_and_skips_defaults():
    plain, loaded = Spring(), LoadedSpring()
    model = Model([plain, loaded], 1, np.array([], dtype=int), linear_solver="superlu")
    assert model.hooked["update"] == [loaded] and model.hooked["correct"] == [loaded]
    assert model.hooked["adapt"] == [] and model.hooked["admissible"] == []
    model.update(1.0)
    assert loaded.a == 1.0 and plain.a == 0.0
    res = newton(model, np.zeros(1), SolverOptions(rtol=1e-12, force_floor=1e-14))
    # minimum of k u^2/2 + k (u - 1)^2/2 at u = 1/2
    assert res.success and res.u[0] == pytest.approx(0.5, rel=1e-12)
    assert model.correct(res.u) == "ok" and model.correct(np.array([2.0])) == "reject"
    model.freeze(res.u)
    model.adapt(True)  # no item adapts: a no-op
    assert loaded.calls == ["correct", "correct", "freeze"]
    assert model.admissible(res.u) and not model.admissible(np.array([np.nan]))
    # the defaults as documented
    assert plain.correct(res.u) == "ok" and plain.admissible(res.u) is True
    assert plain.update(0.0) is None and plain.commit(res.u) is None and plain.revert() is None


def test_fem_model_rejects_what_is_not_an_item_or_a_backend():
    class Duck:  # the item methods, but not an Item
        def pattern(self):
            return np.array([0]), np.array([0])

    with pytest.raises(TypeError, match="subclass fem.core.items.Item, not Duck"):
        Model([Duck()], 1, np.array([], dtype=int))
    with pytest.raises(TypeError, match="abstract"):
        Item()

    def factory(indptr, indices, ordering=None):
        return object()

    with pytest.raises(TypeError, match="LinearBackend, not object"):
        Model([Spring()], 1, np.array([], dtype=int), linear_solver=factory)


def test_fem_linear_backends_declare_the_low_rank_services():
    """The banded solver offers the capacitance; the base class declares it as not offered,
    so a back end without it is solved by ``1 + p`` right-hand sides."""
    assert issubclass(LinearSolver, LinearBackend)
    from fem.solve import pardiso

    assert issubclass(pardiso.PardisoSolver, LinearBackend)
    base = LinearBackend()
    assert base.capacitance_pays(3) is False and base.resolve(np.ones(2)) is None
    assert base.capacitance(np.ones((2, 1))) is None and base.threads == 1
    import scipy.sparse as sp

    K = sp.csr_matrix(np.array([[4.0, 1.0], [1.0, 3.0]]))
    s = LinearSolver("banded")
    s.setup(K.indptr, K.indices)
    x = s.solve(K, np.array([1.0, 2.0]))
    assert s.capacitance_pays(1) is True
    V = np.array([[1.0], [0.0]])
    assert s.capacitance(V)[0, 0] == pytest.approx(np.linalg.inv(K.toarray())[0, 0], rel=1e-12)
    assert s.resolve(np.array([1.0, 2.0])) == pytest.approx(x, rel=1e-12)
