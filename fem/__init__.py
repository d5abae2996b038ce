"""fem: a 2D plane-strain finite-element model of a rigid probe on a soft substrate.

Independent of :mod:`afmconfocal`'s loaders: it takes plain parameters
(a material, an interface law, a scene).

Modules (one noun each): :mod:`fem.core.mesh` (graded structured quads),
:mod:`fem.core.element` (Q1 geometry and quadrature), :mod:`fem.physics.material` (plane-strain
neo-Hooke laws), :mod:`fem.core.items` (the item interface), :mod:`fem.physics.solid` (Q1/P0 and
1-point Q1/P0-R substrate items), :mod:`fem.physics.hourglass` (hourglass control of the 1-point
element), :mod:`fem.physics.contact` (rigid circular probe item), :mod:`fem.core.path`
(approach/hold/slide), :mod:`fem.core.assembly` (precomputed sparse pattern),
:mod:`fem.solve.linsolve` (banded/SuperLU, the solver factory), :mod:`fem.solve.pardiso` (MKL
PARDISO, optional), :mod:`fem.solve.solver` (Newton and
incrementation), :mod:`fem.problem.spec` (typed, validated scene tables and their defaults),
:mod:`fem.problem.scene` (the model a scene describes), :mod:`fem.post.output` (files),
:mod:`fem.post.plot` (figures, matplotlib imported lazily), :mod:`fem.apps.crosscheck` (FElupe),
:mod:`fem.apps.cli`.
"""

__version__ = "0.1.0"
