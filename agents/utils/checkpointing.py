"""Checkpoint and policy files: atomic, hashed, and loaded without unpickling arbitrary objects.

Every file `save` writes carries a SHA-256 of its content (`HASH_KEY`): the tensors' bytes and the
plain values, in a canonical order, so the hash does not depend on how torch lays out its zip
archive. `load` checks it, so a flipped bit or a run of zeroes in a weight is refused instead of
silently changing the actions. Files written before the hash existed still load, with a warning.
A second key, far from the hash in the file (`MARK_KEY`), says that a hash must be there, so
damage to the hash's own name cannot make a file pass for an old one.

Sizes are checked before anything is allocated by them: the file (`MAX_FILE_BYTES`), what its
archive declares it expands to (the same limit), its records (`MAX_RECORDS`) and its pickle
(`MAX_PICKLE_BYTES`), and the tensors torch.load returns, counted by their shapes (a stride-0
view of a 4-byte storage can declare 40 GB), with at most `MAX_VALUES` values nested at most
`MAX_DEPTH` deep. `policies` checks a network's sizes before building it.
"""

import hashlib
import io
import os
import time
import warnings
import zipfile

import torch

from agents.utils import files

HASH_KEY = 'content_sha256'
MARK_KEY = 'content_hashed'  # Written first, the hash last.
_ZIP_MAGIC = b'PK\x03\x04'  # torch.save writes a zip archive.
# The largest checkpoint or policy file, and the most its archive and its tensors may declare.
# A SAC checkpoint, the largest kind, holds about 11.5 copies of its policy (critics, targets,
# Adam's moments): 3.6 MB at 256x256, about 190 MB for networks at policies.MAX_PARAMETERS.
MAX_FILE_BYTES = 256 << 20
MAX_VALUES = 100_000  # Dict keys and values, list items; a SAC checkpoint holds 742.
MAX_DEPTH = 100  # Nesting; a checkpoint nests 6 deep. Hashing recurses, so this bounds it.
# torch.load unpickles in Python, at a few microseconds an opcode of 2 bytes: the SAC
# checkpoint's pickle is 12 kB, and 512 KiB takes under a second. Records: it has 102.
MAX_PICKLE_BYTES = 512 << 10
MAX_RECORDS = 10_000
_RECORD_MAGIC = b'PK\x01\x02'  # Starts each entry of a zip's central directory.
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


def _too_large(path, what, size, limit):
  return CheckpointError(f'{path!r}: {what} {size:,} bytes, past the limit of {limit:,} bytes '
                         '(MAX_FILE_BYTES in agents/utils/checkpointing.py).')


def read(path):
  """The bytes of the file at `path` (at most MAX_FILE_BYTES); raises CheckpointError if there is
  none, or it is larger."""
  if not os.path.isfile(path):
    raise CheckpointError(f'No checkpoint at {path!r}.')
  try:
    with open(path, 'rb') as f:
      size = os.fstat(f.fileno()).st_size
      # Bounded by what is read too, for a file that grows meanwhile.
      data = f.read(MAX_FILE_BYTES + 1) if size <= MAX_FILE_BYTES else b''
  except OSError as e:
    raise CheckpointError(f'Cannot read {path!r}: {e.strerror}.') from e
  if max(size, len(data)) > MAX_FILE_BYTES:
    raise _too_large(path, 'the file holds', max(size, len(data)), MAX_FILE_BYTES)
  return data


def _check_archive(data, path):
  """Refuses an archive of more than MAX_RECORDS records, that expands past MAX_FILE_BYTES (torch
  allocates each record's size), or whose pickle is longer than MAX_PICKLE_BYTES."""
  records = data.count(_RECORD_MAGIC)  # An upper bound, counted before zipfile lists them.
  if records > MAX_RECORDS:
    raise CheckpointError(f'{path!r}: its archive holds up to {records:,} records, past the limit '
                          f'of {MAX_RECORDS:,} (MAX_RECORDS in agents/utils/checkpointing.py).')
  try:
    infos = zipfile.ZipFile(io.BytesIO(data)).infolist()
  except Exception as e:  # pylint: disable=broad-except
    # Damaged archives raise almost anything (BadZipFile, ValueError, struct.error, EOFError...).
    reason = (str(e).strip().splitlines() or [''])[0][:200]
    raise CheckpointError(f'Checkpoint {path!r} is corrupt, truncated or not a locogen '
                          f'checkpoint ({type(e).__name__}: {reason}).') from None
  declared = sum(info.file_size for info in infos)
  if declared > MAX_FILE_BYTES:  # torch.save stores records uncompressed; a crafted one need not.
    raise _too_large(path, 'its archive expands to', declared, MAX_FILE_BYTES)
  for info in infos:
    if info.filename.endswith('data.pkl') and info.file_size > MAX_PICKLE_BYTES:
      raise CheckpointError(
          f'{path!r}: its pickle ({info.filename}) is {info.file_size:,} bytes, past the limit '
          f'of {MAX_PICKLE_BYTES:,} (MAX_PICKLE_BYTES in agents/utils/checkpointing.py).')


def _name(entry):
  """How an error names the value at `entry` of `_check_sizes`' walk: state_dict['log_std']."""
  keys = []
  while entry[2] is not None:
    entry, key = entry[2]
    keys.append(key)
  if not keys:
    return 'the file'
  first = keys.pop()
  name = (first if isinstance(first, str) else repr(first)) + ''.join(
      f'[{key!r}]' for key in reversed(keys))
  return name if len(name) <= 80 else f'{name[:50]}...{name[-27:]}'  # One readable line.


def _check_sizes(state, path):
  """Refuses a state past MAX_VALUES values, MAX_DEPTH levels or MAX_FILE_BYTES of tensors.

  Each tensor counts by its shape, each time it appears: that is what hashing it (and using it)
  would allocate and read. Runs before the hash, and allocates nothing by what it counts.
  """
  values, size, stack = 1, 0, [(state, 0, None)]  # (value, depth, (parent entry, key)).
  while stack:
    entry = stack.pop()
    value, depth, _ = entry
    if isinstance(value, torch.Tensor):
      if value.layout != torch.strided or value.device.type != 'cpu':
        raise CheckpointError(f'{path!r}: {_name(entry)} is a {value.layout} tensor on '
                              f'{value.device}, not a dense one with its data.')
      size += value.numel() * value.element_size()
      if size > MAX_FILE_BYTES:
        raise _too_large(path, f'{_name(entry)} (shape {tuple(value.shape)}) brings its tensors '
                         'to', size, MAX_FILE_BYTES)
    elif isinstance(value, (dict, list, tuple)):
      values += 2 * len(value) if isinstance(value, dict) else len(value)
      if values > MAX_VALUES or depth >= MAX_DEPTH:  # Counted before anything is pushed.
        raise CheckpointError(
            f'{path!r}: {_name(entry)} makes the file hold more than {MAX_VALUES:,} values or '
            f'nest deeper than {MAX_DEPTH} (MAX_VALUES, MAX_DEPTH in '
            'agents/utils/checkpointing.py).')
      # Only what can hold more is walked: plain values and empty containers were counted.
      items = value.items() if isinstance(value, dict) else enumerate(value)
      for key, item in items:
        for part in (key, item) if isinstance(value, dict) else (item,):
          if isinstance(part, torch.Tensor) or (isinstance(part, (dict, list, tuple)) and part):
            stack.append((part, depth + 1, (entry, key)))


def decode(data, path):
  """The state in `data`, the bytes of the file at `path`, with its hash checked."""
  if not data:
    raise CheckpointError(f'{path!r} is empty (a run killed while writing it?).')
  if not data.startswith(_ZIP_MAGIC):
    raise CheckpointError(f'{path!r} is not a locogen checkpoint or policy file (it starts with '
                          f'{data[:16]!r}, not a PyTorch archive).')
  _check_archive(data, path)
  try:
    state = torch.load(io.BytesIO(data), map_location='cpu', weights_only=True)
  except Exception as e:  # pylint: disable=broad-except
    # Damaged archives raise almost anything (IndexError, KeyError, RuntimeError...).
    reason = (str(e).strip().splitlines() or [''])[0][:200]
    raise CheckpointError(f'Checkpoint {path!r} is corrupt, truncated or not a locogen '
                          f'checkpoint ({type(e).__name__}: {reason}).') from None
  if not isinstance(state, dict):
    raise CheckpointError(f'{path!r} holds a {type(state).__name__}, not a locogen checkpoint.')
  _check_sizes(state, path)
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
