"""The kinds of policy file `load_policy` reads: `{kind: load(path, state) -> policy}`.

Each kind is registered by the module that defines it (`register(KIND, load)` beside its loader):
'gaussian' by `file_format`, 'selector', 'steer' and 'squashed_gaussian' by the modules of those
names here, which `agents.policies` imports. So loading a file imports what that file needs and no
learning method. A kind kept outside this repository is registered by a module named in the
environment variable LOCOGEN_POLICY_KINDS (comma-separated module names), imported when a file's
kind is not yet known.
"""

import importlib
import os
from typing import Callable, Optional

EXTRA_KINDS_VARIABLE = 'LOCOGEN_POLICY_KINDS'

_loaders = {}
_extra_imported = False


def register(kind: str, load: Callable) -> Callable:
  """Makes `load(path, state)` the loader of files of `kind`; returns it."""
  if _loaders.get(kind, load) is not load:
    raise ValueError(f'Policy kind {kind!r} is registered twice: by {_loaders[kind].__module__} '
                     f'and {load.__module__}.')
  _loaders[kind] = load
  return load


def _import_extra():
  global _extra_imported
  if not _extra_imported:
    _extra_imported = True
    for name in os.environ.get(EXTRA_KINDS_VARIABLE, '').split(','):
      if name.strip():
        importlib.import_module(name.strip())


def loader(kind: str) -> Optional[Callable]:
  """The loader of files of `kind`, or None when no module registers that kind."""
  if kind not in _loaders:
    _import_extra()
  return _loaders.get(kind)


def names() -> tuple:
  """Every registered kind, in registration order."""
  _import_extra()
  return tuple(_loaders)
