"""agents/tools/start_states.py: the pool of start states it records, and its command line."""

import os
import subprocess
import sys

import numpy as np
import pytest

import locogen_suite
from locogen_suite import start_states as start_state_pools
from tests import helpers
from tests.agents.helpers import RECORDED as _RECORDED
from tests.agents.helpers import pool_file  # pylint: disable=unused-import

ROOT = helpers.REPO


def test_the_pool_round_trips(pool_file):
  path, pool = pool_file
  loaded = start_state_pools.read(path)
  assert sorted(loaded) == sorted(pool)
  for key, array in pool.items():
    np.testing.assert_array_equal(loaded[key], array)
    assert loaded[key].dtype == array.dtype
  assert loaded['qpos'].shape[1:] == (15,) and loaded['qvel'].shape[1:] == (14,)
  assert list(loaded['sources']) == list(_RECORDED)
  assert os.listdir(os.path.dirname(path)) == ['pool.npz']  # No temporary file is left.


def test_recorded_states_are_at_the_origin_after_reaching_speed(pool_file):
  _, pool = pool_file
  assert len(pool['qpos']) == 2 * 2 * 3  # Every episode reached 1 m/s and gave its 3 states.
  np.testing.assert_array_equal(pool['qpos'][:, :2], 0.0)
  assert np.all(pool['time'] >= 0.5)  # The speed is a 0.5 s mean: none is drawn before.
  headings = [locogen_suite.HEADINGS[pool['sources'][s]] for s in pool['source']]
  np.testing.assert_allclose(pool['heading'], headings)
  assert np.mean(pool['speed']) > 1.0


def _run(*args):
  return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True,
                        timeout=120, check=False)


def test_the_recorder_command_line_writes_a_pool(tmp_path):
  out = str(tmp_path / 'pool.npz')
  done = _run('agents/tools/start_states.py', f'--out={out}', '--policies=walk_pos_x',
              '--episodes=1', '--seconds=1.5', '--min_speed=0.5', '--per_episode=2')
  assert done.returncode == 0, done.stderr
  assert '[1/1] walk_pos_x: 2 states' in done.stdout
  assert start_state_pools.read(out)['qpos'].shape == (2, 15)


def test_the_pool_format_refuses_what_the_tasks_refuse(tmp_path, pool_file):
  _, pool = pool_file
  bad = dict(pool, qpos=pool['qpos'] * 2)  # The torso's quaternion is no longer a unit one.
  with pytest.raises(ValueError, match='unit norm'):
    start_state_pools.save(str(tmp_path / 'bad.npz'), bad)
  with pytest.raises(ValueError, match='this Ant has nq=16'):
    start_state_pools.save(str(tmp_path / 'bad.npz'), pool, nq=16, nv=14)
