"""fem.problem: scenes: TOML and typed specs to a built model.
"""
