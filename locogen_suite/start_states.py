"""Pools of start states: recorded (qpos, qvel) that `Walk` episodes may start from, read from a
.npz without unpickling anything and checked before any episode uses them.

This module owns the pool format: `save` writes a pool, `read` reads all of its arrays and
`load` its states, each checked the same way. A pool is a compressed .npz of
  qpos [N, nq], qvel [N, nv]: the states (float64), a free joint's pose at qpos[:, :7];
and, as agents/tools/start_states.py records them, what each state came from:
  source [N]: index into sources [K], the policies' names;
  heading [N]: the world heading (radians) the policy walked along;
  time [N], speed [N]: seconds into its episode, and the 0.5 s mean speed along the heading there.
"""

import collections.abc
import os
import zipfile

import numpy as np

from locogen_suite import array_files

_QUATERNION_TOLERANCE = 1e-6  # MuJoCo keeps the free joint's quaternion normalised to rounding.


def _where(path):
  return f'start_states file {os.fsdecode(path)!r}'


def _arrays(path, keys=None):
  """{name: array} of the .npz at `path` (those in `keys`, all by default), unpickling nothing."""
  where = _where(path)
  try:  # Sizes checked before the data is read (array_files.MAX_START_STATES).
    return array_files.load(path, keys, where=where)
  except array_files.TooLarge:
    raise
  except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
    raise ValueError(f'{where} cannot be read as a .npz of arrays (it is never unpickled): '
                     f'{e}') from e


def _sizes(pool, nq, nv):
  """The model's sizes, where given; else the pool's own widths (a pool of any such model)."""
  widths = [np.shape(pool.get(key, ()))[1:2] for key in ('qpos', 'qvel')]
  return [size if size is not None else (width[0] if width else 0)
          for size, width in zip((nq, nv), widths)]


def load(source, nq, nv):
  """Returns a pool of start states of a model whose qpos starts with a free joint: read-only
  float64 (qpos [N, nq], qvel [N, nv]).

  Args:
    source: A .npz file (a path) holding arrays `qpos` and `qvel`, as `save` writes it, read
      without unpickling anything; a mapping with those two arrays; or one [N, nq + nv] array
      of each state's qpos and qvel side by side.
    nq, nv: The model's sizes.

  Raises:
    ValueError: If the file cannot be read as such, or the states are not N >= 1 real, finite
      states of the model (nq positions with a unit quaternion at 3:7, nv velocities).
  """
  where = 'start_states'
  if isinstance(source, (str, bytes, os.PathLike)):
    where = _where(source)
    source = _arrays(source, ('qpos', 'qvel'))
  return _checked(source, nq, nv, where)


def _checked(source, nq, nv, where):
  """The read-only float64 (qpos, qvel) of a mapping or a side-by-side array; ValueError naming
  `where` unless they are N >= 1 real, finite states of the model."""
  if isinstance(source, collections.abc.Mapping):
    missing = [key for key in ('qpos', 'qvel') if key not in source]
    if missing:
      raise ValueError(f'{where} lacks {missing}: it must hold arrays qpos [N, {nq}] and qvel '
                       f'[N, {nv}].')
    qpos, qvel = np.asarray(source['qpos']), np.asarray(source['qvel'])
  else:
    states = np.asarray(source)
    if states.ndim != 2 or states.shape[1] != nq + nv:
      raise ValueError(f'{where} must be [N, {nq + nv}] (qpos and qvel side by side), got shape '
                       f'{states.shape}.')
    qpos, qvel = states[:, :nq], states[:, nq:]
  for name, array, size in (('qpos', qpos, nq), ('qvel', qvel, nv)):
    if array.dtype.kind not in 'iuf':
      raise ValueError(f'{where}: {name} must hold real numbers, got dtype {array.dtype}.')
    if array.ndim != 2 or array.shape[1] != size or not len(array):
      raise ValueError(f'{where}: {name} must be [N, {size}] with N >= 1 (this Ant has nq={nq}, '
                       f'nv={nv}), got shape {array.shape}.')
    if not np.all(np.isfinite(array)):
      raise ValueError(f'{where}: {name} holds NaN or inf.')
  if len(qpos) != len(qvel):
    raise ValueError(f'{where}: qpos has {len(qpos)} states and qvel {len(qvel)}.')
  norms = np.linalg.norm(qpos[:, 3:7], axis=1)
  worst = int(np.argmax(abs(norms - 1)))
  if abs(norms[worst] - 1) > _QUATERNION_TOLERANCE:
    raise ValueError(f'{where}: the torso quaternion qpos[:, 3:7] must have unit norm; state '
                     f'{worst} has norm {norms[worst]:.6g}.')
  pool = np.array(qpos, np.float64), np.array(qvel, np.float64)
  for array in pool:
    array.flags.writeable = False  # Shared by every episode: set into physics, never changed.
  return pool


def read(path, nq=None, nv=None):
  """Returns every array of the pool file at `path` as {name: array}, unpickling nothing; its
  states are checked as `load` checks them (against nq and nv where given, else their own
  widths)."""
  pool = _arrays(path)
  _checked(pool, *_sizes(pool, nq, nv), _where(path))
  return pool


def save(file, pool, nq=None, nv=None):
  """Writes `pool` ({name: array}, qpos and qvel at least) to `file` (a path, to which nothing
  is added, or a binary file object) as a compressed .npz; refuses a pool that `load` would
  refuse (against nq and nv where given, else the pool's own widths)."""
  _checked(pool, *_sizes(pool, nq, nv), 'start_states')
  if isinstance(file, (str, bytes, os.PathLike)):
    with open(file, 'wb') as f:  # A file object: numpy adds no '.npz' to its name.
      np.savez_compressed(f, **pool)
  else:
    np.savez_compressed(file, **pool)
