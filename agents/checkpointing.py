"""Checkpoint and policy files: atomic, hashed, and loaded without unpickling arbitrary objects.

Every file `save` writes carries a SHA-256 of its content (`HASH_KEY`): the tensors' bytes and the
plain values, in a canonical order, so the hash does not depend on how torch lays out its zip
archive. `load` checks it, so a flipped bit or a run of zeroes in a weight is refused instead of
silently changing the actions. Files written before the hash existed still load, with a warning.
A second key, far from the hash in the file (`MARK_KEY`), says that a hash must be there, so
damage to the hash's own name cannot make a file pass for an old one.
"""

import hashlib
import io
import os
import time
import warnings

import torch

from agents import files

HASH_KEY = 'content_sha256'
MARK_KEY = 'content_hashed'  # Written first, the hash last.
_ZIP_MAGIC = b'PK\x03\x04'  # torch.save writes a zip archive.
_warned = set()


class CheckpointError(ValueError):
  """A checkpoint is missing, corrupt, or does not match the run that loads it."""


def _feed(digest, value):
  """Adds `value` to `digest` in a canonical, type-tagged encoding."""
  if isinstance(value, torch.Tensor):
    tensor = value.detach().cpu().contiguous()
    digest.update(f'T{tensor.dtype}{tuple(tensor.shape)}:'.encode())
    digest.update(tensor.reshape(-1).view(torch.uint8).numpy())
  elif isinstance(value, dict):
    digest.update(f'D{len(value)}:'.encode())
    for key in sorted(value, key=lambda k: (type(k).__name__, repr(k))):
      _feed(digest, key)
      _feed(digest, value[key])
  elif isinstance(value, (list, tuple)):
    digest.update(f'{"L" if isinstance(value, list) else "U"}{len(value)}:'.encode())
    for item in value:
      _feed(digest, item)
  elif isinstance(value, str):
    encoded = value.encode('utf-8', 'surrogatepass')
    digest.update(f'S{len(encoded)}:'.encode() + encoded)
  elif value is None or isinstance(value, bool):
    digest.update(f'B{value}:'.encode())
  elif isinstance(value, int):
    digest.update(f'I{value}:'.encode())
  elif isinstance(value, float):
    digest.update(f'F{value.hex()}:'.encode())  # Exact, NaN and inf included.
  else:
    raise TypeError(f'Cannot store a {type(value).__name__} in a checkpoint; use tensors, '
                    'dicts, lists, numbers and strings.')


def content_hash(state):
  """The SHA-256 (hex) of `state`'s content, as stored under HASH_KEY."""
  digest = hashlib.sha256()
  _feed(digest, state)
  return digest.hexdigest()


def save(state, path):
  """Writes dict `state` (tensors, dicts, lists, numbers, strings) with its hash, atomically."""
  if not isinstance(state, dict) or HASH_KEY in state or MARK_KEY in state:
    raise TypeError(f'A checkpoint is a dict without the keys {MARK_KEY!r} and {HASH_KEY!r}.')
  buffer = io.BytesIO()  # Written in memory: the archive then holds no temporary file name.
  torch.save({MARK_KEY: 1, **state, HASH_KEY: content_hash(state)}, buffer)
  files.write_bytes(path, buffer.getvalue())


def read(path):
  """The bytes of the file at `path`; raises CheckpointError if there is none."""
  if not os.path.isfile(path):
    raise CheckpointError(f'No checkpoint at {path!r}.')
  try:
    with open(path, 'rb') as f:
      return f.read()
  except OSError as e:
    raise CheckpointError(f'Cannot read {path!r}: {e.strerror}.') from e


def decode(data, path):
  """The state in `data`, the bytes of the file at `path`, with its hash checked."""
  if not data:
    raise CheckpointError(f'{path!r} is empty (a run killed while writing it?).')
  if not data.startswith(_ZIP_MAGIC):
    raise CheckpointError(f'{path!r} is not a locogen checkpoint or policy file (it starts with '
                          f'{data[:16]!r}, not a PyTorch archive).')
  try:
    state = torch.load(io.BytesIO(data), map_location='cpu', weights_only=True)
  except Exception as e:  # pylint: disable=broad-except
    # Damaged archives raise almost anything (IndexError, KeyError, RuntimeError...).
    reason = (str(e).strip().splitlines() or [''])[0][:200]
    raise CheckpointError(f'Checkpoint {path!r} is corrupt, truncated or not a locogen '
                          f'checkpoint ({type(e).__name__}: {reason}).') from None
  if not isinstance(state, dict):
    raise CheckpointError(f'{path!r} holds a {type(state).__name__}, not a locogen checkpoint.')
  stored, marked = state.pop(HASH_KEY, None), state.pop(MARK_KEY, None)
  if (stored is None) != (marked is None) or marked not in (None, 1):
    raise CheckpointError(f'Checkpoint {path!r} is corrupt: its SHA-256 or the mark that it has '
                          'one is damaged.')
  if stored is None:
    if path not in _warned:
      _warned.add(path)
      warnings.warn(f'{path} has no content SHA-256 (it predates them), so corruption in it '
                    'cannot be detected; save it again to add one.', stacklevel=3)
    return state
  try:
    actual = content_hash(state)
  except TypeError as e:
    raise CheckpointError(f'Checkpoint {path!r} is corrupt ({e}).') from None
  if stored != actual:
    raise CheckpointError(f'Checkpoint {path!r} is corrupt: its content does not match the '
                          'SHA-256 stored in it.')
  return state


def load(path):
  """Loads a file `save` wrote, with `weights_only=True`; raises CheckpointError with a reason."""
  return decode(read(path), path)


class Checkpointer:
  """Saves `state_fn()` to `path` when `interval_seconds` have passed, or when forced."""

  def __init__(self, path, state_fn, interval_seconds=60.0):
    self.path = path
    self._state_fn = state_fn
    self._interval = interval_seconds
    self._last = time.monotonic()

  def maybe_save(self, force=False):
    if force or time.monotonic() - self._last >= self._interval:
      save(self._state_fn(), self.path)
      self._last = time.monotonic()
      return True
    return False
