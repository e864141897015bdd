"""locogen_suite/locogen_ant.py's walk task whose heading turns mid-episode (change_interval), as
the takeover method trains on it."""

import numpy as np
import pytest

import locogen_suite

_QUARTER = (np.pi / 2, np.pi, -np.pi / 2)


def _headings(env, steps, actions=None):
  env.reset()
  headings = [env.task.heading]
  for t in range(steps):
    env.step(np.zeros(8) if actions is None else actions[t])
    headings.append(env.task.heading)
  return np.array(headings)


def test_the_heading_turns_by_quarters_and_halves_at_the_mean_interval():
  env = locogen_suite.load('locogen_ant', 'walk',
                           task_kwargs={'change_interval': 0.5, 'time_limit': 1000, 'random': 3})
  headings = _headings(env, 4000)
  turns = np.diff(headings)
  turns = turns[turns != 0]
  turns = np.remainder(turns + np.pi, 2 * np.pi) - np.pi  # In [-pi, pi).
  assert np.isclose(np.abs(turns)[:, None], np.abs(_QUARTER), rtol=0, atol=1e-9).any(1).all()
  # 4000 steps of 0.05 s at one turn a 0.5 s on average: about 400 turns, a third of each kind.
  assert 330 < len(turns) < 470
  for size in (np.pi / 2, np.pi):
    share = np.mean(np.isclose(np.abs(turns), size))
    assert (0.2 < share < 0.47) if size == np.pi else (0.53 < share < 0.8)
  assert env.task.changes_command


def test_without_turns_the_seeded_episodes_are_unchanged():
  plain = locogen_suite.load('locogen_ant', 'walk', task_kwargs={'random': 5})
  inf = locogen_suite.load('locogen_ant', 'walk',
                           task_kwargs={'random': 5, 'change_interval': float('inf')})
  actions = np.random.RandomState(0).uniform(-1, 1, (300, 8))
  np.testing.assert_array_equal(_headings(plain, 300, actions), _headings(inf, 300, actions))
  np.testing.assert_array_equal(plain.physics.data.qpos, inf.physics.data.qpos)
  assert not plain.task.changes_command


@pytest.mark.parametrize('interval', [0, -1.0, float('nan'), 'often', [1.0]])
def test_change_interval_must_be_a_positive_number(interval):
  with pytest.raises(ValueError, match='change_interval must be a positive number'):
    locogen_suite.load('locogen_ant', 'walk', task_kwargs={'change_interval': interval})


def test_a_fixed_heading_task_refuses_turns():
  with pytest.raises(ValueError, match='change_interval is for the walk task'):
    locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'change_interval': 3.0})
