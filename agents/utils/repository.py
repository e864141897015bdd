"""The repository, and how records name its files: relative to it, the same on any checkout.

A results JSON or a policy file's metadata is committed with the results it holds; an absolute
path in it would name the folders of the machine it was made on.
"""

import os

# This file is agents/utils/repository.py; the folder that holds agents/ is the repository (an
# editable install) or site-packages.
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _inside(folder, path):
  return os.path.commonpath([folder, path]) == folder


def recorded_path(path: str | os.PathLike) -> str:
  """`path` as a record names it: relative to the repository if it is an absolute path inside
  it (links resolved, if need be), else as given (a relative path, a pretrained controller's
  name, a file elsewhere)."""
  path = os.fspath(path)
  if not os.path.isabs(path):
    return path
  for root, target in ((ROOT, os.path.normpath(path)),
                       (os.path.realpath(ROOT), os.path.realpath(path))):
    if _inside(root, target):
      return os.path.relpath(target, root)
  return path
