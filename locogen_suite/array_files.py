"""Arrays read from .npz and .npy files, with the sizes they declare checked before any is read.

`np.load` allocates what an array's header declares and only then reads the data, so a 2.3 MB
compressed file of zeros makes it allocate 2.3 GB. `load` reads every header first (numpy's
format module reads them without the data), checks the shapes against the limits below and
against the bytes the file holds, and only then reads the arrays. Nothing is ever unpickled.

The array files locogen reads are start-state pools (`locogen_ant.load_start_states`), so the
limits are a pool's: `MAX_START_STATES` rows (states), `MAX_POOL_BYTES` of arrays in all.
"""

import math
import os
import zipfile

import numpy as np

# The largest pool read from a file. A recorded pool holds hundreds of states (the pretrained
# one 391); a million are 232 MB of qpos and qvel as float64, which load_start_states reads at
# a peak of 565 MB for the whole process.
MAX_START_STATES = 1_000_000
# A pool's arrays, all together: agents/tools/start_states.py writes 264 bytes a state (qpos, qvel,
# source, heading, time, speed), so 512 leaves room and still bounds a wide array.
MAX_POOL_BYTES = 512 * MAX_START_STATES
_NPY_MAGIC = b'\x93NUMPY'
_ZIP_MAGIC = b'PK\x03\x04'
_HEADER_READERS = {(1, 0): np.lib.format.read_array_header_1_0,
                   (2, 0): np.lib.format.read_array_header_2_0}


class TooLarge(ValueError):
  """A file declares arrays past a limit; the message names the array and the limit."""


def _header(fp, name):
  """(shape, dtype) from the .npy header at `fp`'s position, which it leaves at the data."""
  version = np.lib.format.read_magic(fp)
  if version not in _HEADER_READERS:
    raise ValueError(f'{name} has .npy format version {version}, not 1.0 or 2.0.')
  shape, _, dtype = _HEADER_READERS[version](fp)
  if dtype.hasobject:
    raise ValueError(f'{name} holds Python objects, which are never unpickled.')
  return shape, dtype


def _check(name, shape, dtype, available, total):
  """Refuses an array past the limits, or one that declares more bytes than the file holds."""
  rows = shape[0] if shape else 1
  nbytes = math.prod(shape) * dtype.itemsize  # Python ints: a crafted shape cannot overflow.
  declared = f'{name} declares shape {tuple(shape)} of {dtype}'
  if rows > MAX_START_STATES:
    raise TooLarge(f'{declared}: {rows:,} states, past the limit of {MAX_START_STATES:,} states '
                   '(MAX_START_STATES in locogen_suite/array_files.py).')
  if total + nbytes > MAX_POOL_BYTES:
    raise TooLarge(f'{declared}: {nbytes:,} bytes, past the limit of {MAX_POOL_BYTES:,} bytes of '
                   'arrays in one file (MAX_POOL_BYTES in locogen_suite/array_files.py).')
  if nbytes > available:
    raise ValueError(f'{declared} ({nbytes:,} bytes), but the file holds {available:,} bytes '
                     'of it (truncated?).')
  return total + nbytes


def load(path, keys=None, where=None):
  """Reads a .npz (the arrays named in `keys`, all by default) or a .npy (one array).

  Args:
    path: The file.
    keys: The names of the .npz arrays to read; those absent are left out of the result.
    where: How the error messages name the file; by default its path.

  Returns:
    `{name: array}` for a .npz, the array for a .npy.

  Raises:
    TooLarge: If an array declares more than MAX_START_STATES rows, or the arrays read more than
      MAX_POOL_BYTES all together (before any of their data is read).
    ValueError, OSError, zipfile.BadZipFile: If the file is not such a file, or is damaged.
  """
  where = f'{os.fsdecode(path)!r}' if where is None else where
  with open(path, 'rb') as f:
    magic = f.read(len(_NPY_MAGIC))
    f.seek(0)
    try:
      if magic.startswith(_ZIP_MAGIC):
        return _load_npz(f, keys)
      if magic == _NPY_MAGIC:
        shape, dtype = _header(f, 'the array')
        _check('the array', shape, dtype, os.fstat(f.fileno()).st_size - f.tell(), 0)
        f.seek(0)
        return np.lib.format.read_array(f, allow_pickle=False)
    except TooLarge as e:
      raise TooLarge(f'{where}: {e}') from None
  raise ValueError(f'{where} is neither a .npz nor a .npy file (it starts with {magic!r}).')


def _load_npz(f, keys):
  with zipfile.ZipFile(f) as archive:
    members = {}
    for info in archive.infolist():
      name = info.filename[:-len('.npy')] if info.filename.endswith('.npy') else info.filename
      if keys is None or name in keys:
        members[name] = info
    total = 0
    for name, info in members.items():  # Every header first, then the data.
      with archive.open(info) as member:
        shape, dtype = _header(member, name)
        total = _check(name, shape, dtype, info.file_size - member.tell(), total)
    arrays = {}
    for name, info in members.items():
      with archive.open(info) as member:
        arrays[name] = np.lib.format.read_array(member, allow_pickle=False)
    return arrays
