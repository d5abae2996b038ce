"""fem.core: mesh, element kernels, assembly, probe path and the item protocol.
"""
