"""`selector`: a policy over the frozen primitives, trained with PPO (a policy over policies).

Every `act_every` control steps it chooses "do nothing" or one of the K primitives, and a scale in
[0, 1] on that primitive's action (`selector_environment`). Its action is hybrid: a categorical
choice and a Gaussian scale, with joint log-probabilities (`policies.selector`: the policy, and
its file). It observes the goto observation plus the command in the world frame, the frame its
primitives walk in.
"""

import functools

from agents import policies
from agents.experiments import overrides
from agents.experiments.builder import Builder
from agents.learners import ppo
from agents.methods import ppo as ppo_method
from agents.methods import selector_environment
from agents.policies import primitives

NAME = 'selector'
HELP = 'a policy over the frozen primitives (PPO on a choice and a scale)'
TASKS = ('goto', 'walk')
# A discrete choice explores by its entropy; without a bonus it collapses onto one primitive.
PRESET = dict(hidden=(64, 64), activation='tanh', learner=dict(entropy_cost=0.01))
CONTROLLERS = {'selector': 'goto_selector.pt'}


def builder(config):
  if config.act_every < 1:
    raise ValueError(f'act_every must be at least 1, got {config.act_every}.')
  paths = policies.primitive_paths(config.primitives, primitives.PRIMITIVE_TASKS)
  stacked = primitives.StackedPrimitives.from_policies(
      {task: policies.load_policy(path) for task, path in paths.items()})
  make_environment = functools.partial(
      selector_environment.make_environment, config.domain, config.task,
      dict(config.task_kwargs), config.seed, stacked, config.act_every)
  make_policy = functools.partial(policies.selector.HybridPolicy, num_choices=len(stacked) + 1)
  settings = overrides.settings(config, ppo.PPOConfig())
  return Builder(
      settings, ppo_method.learner_factory(config, settings, make_policy),
      save_policy=lambda path, policy, metadata: policies.selector.save(
          path, policy, paths, config.act_every, metadata),
      make_environment=make_environment, info=selector_environment.info,
      act_every=config.act_every)
