"""fem.solve: Newton iterations, increment control and the linear solvers.
"""
