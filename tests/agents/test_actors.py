"""agents/actors.py: the Gaussian actor samples in training and is deterministic when asked."""

import numpy as np

from agents import actors
from agents import networks
from tests.agents.helpers import reach_network as _reach_network


def test_actor_samples_in_training_and_is_deterministic_when_asked():
  policy = networks.GaussianPolicy(_reach_network())
  obs = {'state': np.zeros((64, 2))}
  sampled = actors.GaussianActor(policy).select_action(obs)
  assert sampled.std() > 0.1
  greedy = actors.GaussianActor(policy, deterministic=True)
  np.testing.assert_array_equal(greedy.select_action(obs), greedy.select_action(obs))
