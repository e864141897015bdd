"""Atomic checkpoint files, loaded without unpickling arbitrary objects."""

import os
import pickle
import time
import zipfile

import torch

from agents import files


class CheckpointError(ValueError):
  """A checkpoint is missing, corrupt, or does not match the run that loads it."""


def save(state, path):
  """Writes `state` (tensors, dicts, lists, numbers, strings) to `path` atomically."""
  with files.atomic_path(path) as temporary:
    torch.save(state, temporary)


def load(path):
  """Loads a checkpoint with `weights_only=True`; raises CheckpointError with a clear reason."""
  if not os.path.isfile(path):
    raise CheckpointError(f'No checkpoint at {path!r}.')
  try:
    return torch.load(path, map_location='cpu', weights_only=True)
  except (RuntimeError, EOFError, zipfile.BadZipFile, pickle.UnpicklingError, OSError) as e:
    raise CheckpointError(f'Checkpoint {path!r} is corrupt or not a locogen checkpoint '
                          f'({type(e).__name__}: {str(e).splitlines()[0][:200]}).') from e


class Checkpointer:
  """Saves `state_fn()` to `path` when `interval_seconds` have passed, or when forced."""

  def __init__(self, path, state_fn, interval_seconds=60.0):
    self.path = path
    self._state_fn = state_fn
    self._interval = interval_seconds
    self._last = time.time()

  def maybe_save(self, force=False):
    if force or time.time() - self._last >= self._interval:
      save(self._state_fn(), self.path)
      self._last = time.time()
      return True
    return False
