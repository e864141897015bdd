"""agents/methods/selector.py: the hybrid policy that picks a primitive and scales it, and the
selector files, which load as goto policies."""

import dm_env
from dm_env import specs
import numpy as np
import pytest
import torch

from agents import actors
from agents import adders
from agents import environment_loop
from agents import networks
from agents import policies
from agents.envs import vector_env
from agents.learners import ppo
from agents.methods import selector
from agents.methods import selector_environment
from agents.methods import steer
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


class _ChoiceEnv(dm_env.Environment):
  """A bandit over [choice, scale]: choice 3 pays the scale, every other choice pays 0."""

  def __init__(self, index=0):
    self._t = 0

  def reset(self):
    self._t = 0
    return dm_env.restart({'x': np.zeros(1)})

  def step(self, action):
    if self._t >= 4:
      return self.reset()
    self._t += 1
    choice, scale = selector_environment.decode(action, 4)
    reward = float(np.clip(scale, 0, 1)) if choice == 2 else 0.0
    step = dm_env.truncation if self._t >= 4 else dm_env.transition
    return step(reward, {'x': np.zeros(1)})

  def observation_spec(self):
    return {'x': specs.Array((1,), np.float64)}

  def action_spec(self):
    return specs.BoundedArray((2,), np.float64, [0.0, 0.0], [4.0, 1.0])


def test_ppo_trains_a_hybrid_policy_to_pick_and_scale():
  torch.manual_seed(0)
  config = ppo.PPOConfig(rollout_length=8, num_epochs=4, num_minibatches=2, learning_rate=3e-3,
                         reward_scale=1.0, anneal_learning_rate=False)
  adder = adders.RolloutAdder(config.rollout_length)
  network = networks.NetworkConfig(('x',), 1, 2, hidden=(16,))
  make_policy = lambda config: selector.HybridPolicy(config, num_choices=5)
  learner = ppo.PPOLearner(network, adder, config, make_policy=make_policy)
  actor = actors.GaussianActor(make_policy(network), learner, adder,
                               action_spec=_ChoiceEnv().action_spec())
  actor.update()
  from agents import agent as agent_lib  # pylint: disable=g-import-not-at-top
  env = vector_env.batched(_ChoiceEnv, 16)
  environment_loop.EnvironmentLoop(env, agent_lib.Agent(actor, learner, adder)).run(
      num_steps=6000)
  choice, scale = learner.policy(torch.zeros(1, 1))[0].tolist()
  assert choice == 3 and scale > 0.9, (choice, scale)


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
