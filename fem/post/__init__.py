"""fem.post: outputs (history, summary, snapshots) and figures.
"""
