"""fem: a 2D plane-strain finite-element model of a rigid probe on a soft substrate.

Independent of :mod:`afmconfocal`'s loaders: it takes plain parameters
(a material, an interface law, a scene).
"""

__version__ = "0.1.0"
