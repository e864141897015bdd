"""compare.py's parts: the protocols as data, the runner with its cache and table, the plots."""
