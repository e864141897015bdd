"""agents/adders/replay.py: the replay table, and the adder that fills it."""

import numpy as np
import pytest

from agents.adders import replay
from agents.envs import vector_env
from tests import fake_envs
from tests.agents.helpers import one_thread  # pylint: disable=unused-import  (autouse)
from tests.agents.helpers import transitions as _transitions


def _collect(make_environment, num_envs, steps, n_step=1, discount=0.99):
  """Runs zero actions for `steps` batch steps; returns every stored transition, oldest first."""
  environment = vector_env.batched(make_environment, num_envs)
  table = replay.ReplayTable(1000, 1, 1)
  adder = replay.ReplayAdder(table, ['t'], n_step=n_step, discount=discount)
  timestep = environment.reset()
  adder.add_first(timestep)
  for _ in range(steps):
    action = np.zeros((num_envs, 1))
    timestep = environment.step(action)
    adder.add(action, timestep)
  return table.newest(len(table))


def test_ring_buffer_wraps_around_and_samples_what_it_holds():
  table = replay.ReplayTable(5, 2, 1)
  table.add(_transitions([0, 1, 2, 3]))
  table.add(_transitions([4, 5, 6]))
  assert len(table) == 5 and table.num_added == 7
  newest = table.newest(5)
  np.testing.assert_array_equal(newest['reward'], [2, 3, 4, 5, 6])
  np.testing.assert_array_equal(newest['next_observation'][:, 0], [3, 4, 5, 6, 7])
  batch = table.sample((3, 50), np.random.default_rng(0))
  assert batch['observation'].shape == (3, 50, 2) and batch['reward'].shape == (3, 50)
  assert set(batch['reward'].ravel()) == {2, 3, 4, 5, 6}  # Rows 0 and 1 were overwritten.
  # Each sampled row is one stored transition, its fields kept together.
  np.testing.assert_array_equal(batch['action'][..., 0], batch['reward'])
  table.add(_transitions(np.arange(10, 22)))  # More than the capacity at once: the newest 5.
  np.testing.assert_array_equal(table.newest(5)['reward'], [17, 18, 19, 20, 21])


def test_sampling_an_empty_table_raises():
  with pytest.raises(ValueError, match='empty'):
    replay.ReplayTable(5, 2, 1).sample(4, np.random.default_rng(0))


def test_adder_skips_the_step_that_only_resets_an_environment():
  # Episodes of 2 and 3 steps, so the two environments reset at different times.
  data = _collect(lambda i: fake_envs.CountingEnv(length=2 + i), num_envs=2, steps=12)
  # A reset would appear as a transition from t = length to the new episode's t = 0.
  np.testing.assert_array_equal(data['next_observation'], data['observation'] + 1)
  # 12 steps: the 2-step env spends 4 of them resetting, the 3-step env 3 (the 12th resets it).
  assert len(data['reward']) == (12 - 4) + (12 - 3)


def test_truncation_bootstraps_and_termination_does_not():
  truncated = _collect(lambda i: fake_envs.CountingEnv(length=3), num_envs=1, steps=3)
  np.testing.assert_array_equal(truncated['discount'], [1, 1, 1])
  terminated = _collect(lambda i: fake_envs.CountingEnv(length=5, terminate_at=2), num_envs=1,
                        steps=2)
  np.testing.assert_array_equal(terminated['discount'], [1, 0])


def test_n_step_returns_by_hand():
  # Rewards are 1, 2, 3, 4 (the step index); gamma 0.5, n = 2. The stored discount is
  # gamma^(k-1) times the environment's, for a k-step transition.
  data = _collect(lambda i: fake_envs.CountingEnv(length=4), num_envs=1, steps=4, n_step=2,
                  discount=0.5)
  order = np.argsort(data['observation'][:, 0])
  np.testing.assert_allclose(data['observation'][order, 0], [0, 1, 2, 3])
  np.testing.assert_allclose(data['reward'][order], [1 + 0.5 * 2, 2 + 0.5 * 3, 3 + 0.5 * 4, 4])
  np.testing.assert_allclose(data['discount'][order], [0.5, 0.5, 0.5, 1])
  np.testing.assert_allclose(data['next_observation'][order, 0], [2, 3, 4, 4])

  # A fall at step 3 zeroes the bootstrap of every transition that reaches it.
  # The 5th step starts a new episode, whose first transition waits for its second step.
  data = _collect(lambda i: fake_envs.CountingEnv(length=5, terminate_at=3), num_envs=1, steps=5,
                  n_step=2, discount=0.5)
  np.testing.assert_allclose(data['observation'][:, 0], [0, 1, 2])
  np.testing.assert_allclose(data['reward'], [1 + 0.5 * 2, 2 + 0.5 * 3, 3])
  np.testing.assert_allclose(data['discount'], [0.5, 0, 0])
  np.testing.assert_allclose(data['next_observation'][:, 0], [2, 3, 3])
