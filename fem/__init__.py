"""fem: a 2D plane-strain finite-element model of a rigid probe on a soft substrate.

Independent of :mod:`afmconfocal`'s loaders: it takes plain parameters
(a material, an interface law, a scene).

Modules (one noun each): :mod:`fem.mesh` (graded structured quads),
:mod:`fem.element` (Q1 geometry and quadrature), :mod:`fem.material` (plane-strain
neo-Hooke laws), :mod:`fem.items` (the item interface), :mod:`fem.solid` (Q1/P0 and
1-point Q1/P0-R substrate items), :mod:`fem.hourglass` (hourglass control of the 1-point
element), :mod:`fem.contact` (rigid circular probe item), :mod:`fem.path`
(approach/hold/slide), :mod:`fem.assembly` (precomputed sparse pattern),
:mod:`fem.linsolve` (banded/SuperLU, the solver factory), :mod:`fem.pardiso` (MKL
PARDISO, optional), :mod:`fem.solver` (Newton and
incrementation), :mod:`fem.spec` (typed, validated scene tables and their defaults),
:mod:`fem.scene` (the model a scene describes), :mod:`fem.output` (files),
:mod:`fem.plot` (figures, matplotlib imported lazily), :mod:`fem.crosscheck` (FElupe),
:mod:`fem.cli`.
"""

__version__ = "0.1.0"
