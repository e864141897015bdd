"""agents/adders/rollout.py: the rollout adder marks terminations, truncations and reset steps."""

import numpy as np

from agents import adders
from agents.envs import vector_env
from tests import fake_envs


def test_adder_marks_termination_truncation_and_reset_steps():
  env = vector_env.batched(
      lambda i: fake_envs.CountingEnv(length=3, terminate_at=2 if i == 0 else None), 2)
  adder = adders.RolloutAdder(length=4)
  timestep = env.reset()
  adder.add_first(timestep)
  for _ in range(4):
    timestep = env.step(np.zeros((2, 1)))
    adder.add(np.zeros((2, 1)), timestep, {'observation': np.zeros((2, 1), np.float32),
                                           'log_prob': np.zeros(2, np.float32),
                                           'next_observation': timestep.observation})
  data = adder.rollout()
  # Env 0 terminates at step 2 (discount 0); env 1 truncates at step 3 (discount 1).
  np.testing.assert_array_equal(data['discount'][:, 0], [1, 0, 1, 1])
  np.testing.assert_array_equal(data['next_last'][:, 0], [0, 1, 0, 0])
  np.testing.assert_array_equal(data['discount'][:, 1], [1, 1, 1, 1])
  np.testing.assert_array_equal(data['next_last'][:, 1], [0, 0, 1, 0])
  # The step that follows a LAST only resets the environment.
  np.testing.assert_array_equal(data['valid'][:, 0], [1, 1, 0, 1])
  np.testing.assert_array_equal(data['valid'][:, 1], [1, 1, 1, 0])
