"""compare.py's parts: the protocols as data, the measuring of rows with its cache and table, the
plots and the switch protocol."""
