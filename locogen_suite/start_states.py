"""Pools of start states: recorded (qpos, qvel) that `Walk` episodes may start from, read from a
.npz without unpickling anything and checked before any episode uses them."""

import collections.abc
import os
import zipfile

import numpy as np

from locogen_suite import array_files

_QUATERNION_TOLERANCE = 1e-6  # MuJoCo keeps the free joint's quaternion normalised to rounding.


def load(source, nq, nv):
  """Returns a pool of start states of a model whose qpos starts with a free joint: read-only
  float64 (qpos [N, nq], qvel [N, nv]).

  Args:
    source: A .npz file (a path) holding arrays `qpos` and `qvel`, as agents/start_states.py
      writes it, read without unpickling anything; a mapping with those two arrays; or one
      [N, 29] array of each state's qpos and qvel side by side.

  Raises:
    ValueError: If the file cannot be read as such, or the states are not N >= 1 real, finite
      states of the model (nq positions with a unit quaternion at 3:7, nv velocities).
  """
  where = 'start_states'
  if isinstance(source, (str, bytes, os.PathLike)):
    where = f'start_states file {os.fsdecode(source)!r}'
    try:  # Sizes checked before the data is read (array_files.MAX_START_STATES).
      source = array_files.load(source, ('qpos', 'qvel'), where=where)
    except array_files.TooLarge:
      raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
      raise ValueError(f'{where} cannot be read as a .npz of arrays (it is never unpickled): '
                       f'{e}') from e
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
