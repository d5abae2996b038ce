"""fem.physics: the physical effects, one item each: substrate (solid, layer, viscoelastic), probe
contact, cohesive interface, self-contact, damping, fold tracking.
"""
