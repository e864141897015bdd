"""Paths that test files at any depth of tests/ share: the repository's root and its controllers."""

import os

# This file is tests/helpers.py: the repository is the folder that holds tests/.
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PRETRAINED = os.path.join(REPO, 'agents', 'pretrained')
