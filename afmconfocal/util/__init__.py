"""Small shared utilities: atomic writes and output locks, robust statistics, a process pool
that stops at once, and the figure helpers every plot shares."""
