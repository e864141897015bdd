"""Atomic checkpoint files, loaded without unpickling arbitrary objects."""

import os
import pickle
import tempfile
import time
import zipfile

import torch


class CheckpointError(ValueError):
  """A checkpoint is missing, corrupt, or does not match the run that loads it."""


def save(state, path):
  """Writes `state` (tensors, dicts, lists, numbers, strings) to `path` atomically.

  The bytes go to a temporary file in the same folder, which is flushed to disk and renamed over
  `path`: a reader, or a run killed mid-write, sees either the old file or the new one.
  """
  folder = os.path.dirname(os.path.abspath(path))
  os.makedirs(folder, exist_ok=True)
  handle, temporary = tempfile.mkstemp(dir=folder, prefix='.tmp-', suffix='.pt')
  try:
    with os.fdopen(handle, 'wb') as f:
      torch.save(state, f)
      f.flush()
      os.fsync(f.fileno())
    os.replace(temporary, path)
  except BaseException:
    if os.path.exists(temporary):
      os.remove(temporary)
    raise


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
