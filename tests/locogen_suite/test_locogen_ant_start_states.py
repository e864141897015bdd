"""locogen_suite/locogen_ant.py's walk tasks that start from a pool of recorded states
(start_states, start_probability), and the pools they refuse (issue 24's crafted ones too)."""

import os

from dm_control import suite
import numpy as np
import pytest

import locogen_suite
from locogen_suite import array_files
from locogen_suite import locogen_ant
from tests import test_crafted_files as crafted
from tests.agents.helpers import pool_file  # pylint: disable=unused-import


def _env(task_name, path_or_states, probability=1.0, seed=0):
  # dm_control's own loader: the task arguments work for everyone who loads the suite.
  return suite.load('locogen_ant', task_name, task_kwargs={
      'start_states': path_or_states, 'start_probability': probability, 'random': seed})


@pytest.mark.parametrize('task_name', ['walk_pos_y', 'walk'])
def test_an_episode_starts_exactly_in_a_recorded_state(pool_file, task_name):
  # No yaw change: the state is set as recorded, so qpos and qvel are equal bit for bit.
  path, pool = pool_file
  env = _env(task_name, path)
  seen = set()
  for _ in range(6):
    timestep = env.reset()
    index = env.task.start_index
    seen.add(index)
    np.testing.assert_array_equal(env.physics.data.qpos, pool['qpos'][index])
    np.testing.assert_array_equal(env.physics.data.qvel, pool['qvel'][index])
    np.testing.assert_array_equal(timestep.observation['joint_velocities'],
                                  pool['qvel'][index][6:])
  assert len(seen) > 1  # States are drawn per episode.


def test_arrays_and_mappings_are_pools_too(pool_file):
  path, pool = pool_file
  side_by_side = np.concatenate([pool['qpos'], pool['qvel']], axis=1)
  starts = []
  for source in (path, {'qpos': pool['qpos'], 'qvel': pool['qvel']}, side_by_side):
    env = _env('walk_neg_x', source, seed=3)
    env.reset()
    starts.append((env.task.start_index, env.physics.data.qpos.copy()))
  for index, qpos in starts[1:]:
    assert index == starts[0][0]
    np.testing.assert_array_equal(qpos, starts[0][1])


def test_start_probability_mixes_pool_and_rest_starts(pool_file):
  path, _ = pool_file
  env = _env('walk_pos_x', path, probability=0.5)
  indices = []
  for _ in range(30):
    env.reset()
    indices.append(env.task.start_index)
    if env.task.start_index is None:  # A rest start: above the origin at the usual height.
      np.testing.assert_allclose(env.physics.data.qpos[:3], [0, 0, 0.75])
  assert 5 < sum(i is None for i in indices) < 25
  never = _env('walk_pos_x', path, probability=0.0)
  for _ in range(5):
    never.reset()
    assert never.task.start_index is None


def test_without_a_pool_the_seeded_starts_are_unchanged():
  # Nothing more is drawn without a pool, so old seeds give the same episodes.
  plain = locogen_suite.load('locogen_ant', 'walk', task_kwargs={'random': 5})
  given = locogen_suite.load('locogen_ant', 'walk', task_kwargs={'random': 5, 'start_states': None})
  for _ in range(3):
    plain.reset()
    given.reset()
    np.testing.assert_array_equal(plain.physics.data.qpos, given.physics.data.qpos)
    assert plain.task.heading == given.task.heading


# ---------------------------------------------------------------------------------------------
# Pools that are refused.

def _states(count=3, nq=15, nv=14):
  qpos = np.zeros((count, nq))
  qpos[:, 2], qpos[:, 3] = 0.6, 1.0
  return {'qpos': qpos, 'qvel': np.zeros((count, nv))}


def _with(**changes):
  return dict(_states(), **changes)


@pytest.mark.parametrize('source, message', [
    (_states(nq=14), r'qpos must be \[N, 15\].*nq=15, nv=14.*\(3, 14\)'),
    (_states(nv=15), r'qvel must be \[N, 14\]'),
    (np.zeros((3, 28)), r'must be \[N, 29\].*\(3, 28\)'),
    (_states(count=0), r'N >= 1'),
    (_with(qvel=np.full((3, 14), np.nan)), r'qvel holds NaN or inf'),
    (_with(qvel=np.zeros((2, 14))), r'qpos has 3 states and qvel 2'),
    (_with(qpos=np.zeros((3, 15))), r'unit norm; state 0 has norm 0'),
    (_with(qpos=np.full((3, 15), 'a')), r'qpos must hold real numbers'),
    ({'qpos': _states()['qpos']}, r"lacks \['qvel'\]"),
])
def test_bad_pools_are_refused_naming_the_problem(source, message):
  with pytest.raises(ValueError, match=message):
    _env('walk_pos_x', source)


@pytest.mark.parametrize('probability', [-0.1, 1.5, float('nan'), 'half', [0.5], True])
def test_start_probability_must_be_in_0_1(probability):
  with pytest.raises(ValueError, match='start_probability'):
    _env('walk', _states(), probability=probability)


class _Unpickled:
  """Creates a folder if it is ever unpickled."""

  def __init__(self, marker):
    self.marker = marker

  def __reduce__(self):
    return os.mkdir, (self.marker,)


def test_a_pickle_in_the_file_is_refused_and_never_run(tmp_path):
  marker = str(tmp_path / 'unpickled')
  path = tmp_path / 'evil.npz'
  np.savez(path, qpos=np.array([_Unpickled(marker)], dtype=object), qvel=np.zeros((1, 14)))
  with pytest.raises(ValueError, match='never unpickled'):
    _env('walk_pos_x', str(path))
  assert not os.path.exists(marker)


@pytest.mark.parametrize('content', [None, b'not a zip'])
def test_a_missing_or_unreadable_file_is_refused(tmp_path, content):
  path = tmp_path / 'pool.npz'
  if content is not None:
    path.write_bytes(content)
  with pytest.raises(ValueError, match=r"start_states file '.*pool.npz' cannot be read"):
    locogen_ant.Walk(start_states=str(path))


def test_the_issues_pool_is_refused_quickly_with_little_memory(tmp_path):
  path = str(tmp_path / 'zeros.npz')
  crafted.write_zero_pool(path, 10_000_000)
  result = crafted.probe('start_states', path)
  assert result['error'].startswith(
      f"TooLarge: start_states file {path!r}: qpos declares shape (10000000, 15) of float64: "
      f'10,000,000 states, past the limit of {array_files.MAX_START_STATES:,} states'), result
  assert result['seconds'] < 2 and result['peak_mb'] < 1024, result
  with pytest.raises(ValueError, match='MAX_START_STATES'):
    locogen_ant.Walk(start_states=path)


def test_a_header_that_declares_more_than_the_file_holds_is_refused(tmp_path):
  path = str(tmp_path / 'pool.npz')
  crafted.write_zip(path, [('qpos.npy', crafted.npy_header((10, 15)), 80),
                            ('qvel.npy', crafted.npy_header((10, 14)), 1120)])
  with pytest.raises(ValueError, match=r"start_states file '.*pool.npz' cannot be read .*qpos "
                                       r'declares shape \(10, 15\) of float64 \(1,200 bytes\)'):
    locogen_ant.load_start_states(path)


_DRAWS = 2000


def test_pool_starts_come_at_their_probability_and_draw_every_state_alike():
  states = _states()
  env = _env('walk_pos_x', states, probability=0.3, seed=9)
  indices = []
  for _ in range(_DRAWS):
    env.reset()
    indices.append(env.task.start_index)
  drawn = np.array([i for i in indices if i is not None])
  # 0.3 of 2,000 resets: 600 +- 20.5.
  assert abs(len(drawn) - 0.3 * _DRAWS) < 90
  counts = np.bincount(drawn, minlength=len(states['qpos']))
  expected = len(drawn) / len(counts)
  assert counts.min() > 0.5 * expected and counts.max() < 1.5 * expected, counts
