"""fem.apps: the fem command line and the analytic / FElupe cross-checks.
"""
