"""agents/methods/selector.py: PPO learns to pick a primitive and scale it with the hybrid
policy."""

import dm_env
from dm_env import specs
import numpy as np
import torch

from agents import actors
from agents import adders
from agents import environment_loop
from agents import networks
from agents import policies
from agents.envs import vector_env
from agents.learners import ppo
from agents.policies import primitives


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
    choice, scale = primitives.decode(action, 4)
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
  make_policy = lambda config: policies.selector.HybridPolicy(config, num_choices=5)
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
