"""Checked reading of a policy file's fields: one CheckpointError naming the field, never a
KeyError at load or a ZeroDivisionError at step two."""

import math

from agents.utils import checkpointing

_REQUIRED = object()


def field(path, state, name, valid, expected, default=_REQUIRED, where=''):
  """`state[name]` if `valid(value)` holds; else a CheckpointError naming the field.

  `expected` says in words what the field must hold; `default` is returned when it is absent
  (without a default, absence is an error). `where` prefixes the name, e.g. 'metadata.'.
  """
  if not isinstance(state, dict):
    raise checkpointing.CheckpointError(
        f'{path!r}: {where.rstrip(".") or "the file"} must be a dict, got {type(state).__name__}.')
  if name not in state:
    if default is _REQUIRED:
      raise checkpointing.CheckpointError(f'{path!r} lacks {where}{name} ({expected}).')
    return default
  value = state[name]
  try:
    ok = bool(valid(value))
  except (TypeError, ValueError):
    ok = False
  if not ok:
    raise checkpointing.CheckpointError(
        f'{path!r} has an invalid {where}{name}: {repr(value)[:80]} (expected {expected}).')
  return value


def is_number(value):
  """A finite int or float (not a bool)."""
  return (isinstance(value, (int, float)) and not isinstance(value, bool) and
          math.isfinite(value))


def is_count(value):
  """An int of at least 1 (not a bool)."""
  return isinstance(value, int) and not isinstance(value, bool) and value >= 1


def is_dict(value):
  return isinstance(value, dict)
