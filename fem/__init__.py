"""fem: a 2D plane-strain finite-element model of a rigid probe on a soft substrate.

Independent of :mod:`afmconfocal`'s loaders: it takes plain parameters (a material, an
interface law, a scene). Its layers import only downward:

- :mod:`fem.core`: ``mesh`` (graded structured quads), ``element`` (Q1 geometry and
  quadrature), ``assembly`` (precomputed sparse pattern), ``path`` (approach / hold /
  slide / retract), ``items`` (the item interface);
- :mod:`fem.physics`: one item per effect, present only when a scene asks for it:
  ``solid`` (Q1/P0 and the 1-point Q1/P0-R with ``hourglass`` control), ``material``
  (plane-strain neo-Hooke laws), ``viscoelastic`` (Prony), ``layer``, ``contact`` (the
  rigid probe), ``cohesive``, ``selfcontact``, ``damping``, ``folds`` (fold tracking);
- :mod:`fem.solve`: ``solver`` (Newton and incrementation), ``linsolve`` (banded /
  SuperLU), ``pardiso`` (MKL PARDISO, optional), ``backends`` (the solver factory),
  ``lowrank`` (self-contact by Woodbury);
- :mod:`fem.problem`: ``spec`` (typed, validated scene tables and their defaults),
  ``scene`` (the model a scene describes);
- :mod:`fem.post`: ``output`` (files), ``plot`` (figures, matplotlib imported lazily);
- :mod:`fem.apps`: ``cli``, ``jkr`` (the analytic pull-off check), ``crosscheck`` (FElupe).
"""

__version__ = "0.1.0"
