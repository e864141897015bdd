"""Methods: what `run.py --agent=NAME` trains, one module each, listed in `agents/registry.py`.

This package's __init__ imports nothing, so that environment workers can import a torch-free
method module (such as `selector_environment`) without paying for the others.
"""
