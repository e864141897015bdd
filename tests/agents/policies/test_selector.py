"""agents/policies/selector.py: the hybrid policy that picks a primitive and scales it, and the
selector files, which load as goto policies."""

import numpy as np
import pytest
import torch

from agents import networks
from agents import policies
from agents.policies import selector
from agents.policies import steer
from agents.utils import checkpointing
import locogen_suite
from tests.agents.helpers import ant_policy as _ant_policy
from tests.agents.helpers import primitive_files_of_four_networks  # pylint: disable=unused-import


def test_hybrid_policy_log_prob_and_deterministic_action():
  config = networks.NetworkConfig(('x',), 3, 2, hidden=(8,))
  policy = selector.HybridPolicy(config, num_choices=5)
  obs = torch.randn(6, 3)
  action, log_prob = policy.sample(obs)
  distribution = policy.distribution(obs)
  assert action.shape == (6, 2) and set(action[:, 0].tolist()) <= {0., 1., 2., 3., 4.}
  torch.testing.assert_close(distribution.log_prob(action).sum(-1), log_prob)
  logits, scale = policy._heads(obs)  # pylint: disable=protected-access
  torch.testing.assert_close(policy(obs), torch.stack([logits.argmax(-1).float(), scale], -1))
  assert distribution.entropy().shape == (6, 2)


def test_selector_and_steer_files_load_as_goto_policies(primitive_files, tmp_path):
  network = networks.NetworkConfig(('joint_angles', 'command'), 10, 2, hidden=(8,))
  path = str(tmp_path / 'runs' / 'selector.pt')
  selector.save(path, selector.HybridPolicy(network, num_choices=5), primitive_files, act_every=2)
  steer_path = str(tmp_path / 'steer.pt')
  steer.save(steer_path, primitive_files, goal_radius=0.5)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  for loaded in (policies.load_policy(path), policies.load_policy(steer_path)):
    timestep = env.reset()
    for _ in range(5):
      action = loaded(timestep)
      assert action.shape == (8,) and np.all(np.abs(action) <= 1)
      timestep = env.step(action)


def test_selector_file_refuses_a_replaced_primitive(primitive_files, tmp_path):
  network = networks.NetworkConfig(('joint_angles',), 8, 2, hidden=(8,))
  path = str(tmp_path / 'selector.pt')
  selector.save(path, selector.HybridPolicy(network, num_choices=5), primitive_files, act_every=2)
  policies.save_policy(primitive_files['walk_neg_y'], _ant_policy(9).policy)
  with pytest.raises(checkpointing.CheckpointError, match='SHA-256'):
    policies.load_policy(path)


def test_selector_function_holds_its_choice(primitive_files, tmp_path):
  network = networks.NetworkConfig(('joint_angles',), 8, 2, hidden=(8,))
  path = str(tmp_path / 'selector.pt')
  selector.save(path, selector.HybridPolicy(network, num_choices=5), primitive_files, act_every=3)
  loaded = policies.load_policy(path)
  calls = []
  select = loaded.select
  loaded.select = lambda observation: calls.append(1) or select(observation)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  timestep = env.reset()
  for _ in range(7):
    timestep = env.step(loaded(timestep))
  assert len(calls) == 3  # Steps 0, 3 and 6.
