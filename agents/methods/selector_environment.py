"""The environment a selector acts in: its action picks and scales one of the frozen primitives.

This module is free of torch: environment worker processes import it to build their environments.
`SelectorEnvironment` turns a goto environment into one whose action is a choice (do nothing, or
primitive 1..K) and a scale in [0, 1] (`primitives.compose`), held for `act_every` control steps,
and whose observation adds the command in the world frame.
"""

import dm_env
from dm_env import specs
import numpy as np

from agents.envs import environments
from agents.envs import observations
from agents.policies import primitives


class SelectorEnvironment(dm_env.Environment):
  """A dm_env environment whose action picks and scales a primitive for `act_every` steps.

  The reward is the mean of the inner rewards (so it stays in [0, 1]) and the discount their
  product: a fall ends the episode with discount 0 as before. `control_steps` is how many inner
  control steps the last step took (fewer than `act_every` when the episode ended inside it), so
  reward * control_steps is the inner return and budgets can be counted in control steps.
  """

  def __init__(self, environment, stacked, act_every=1):
    if act_every < 1:
      raise ValueError(f'act_every must be at least 1, got {act_every}.')
    self._environment = environment
    self._primitives = stacked  # StackedPrimitives.
    self._act_every = act_every
    self._timestep = None
    self.control_steps = 0

  @property
  def physics(self):
    return self._environment.physics

  @property
  def task(self):
    return self._environment.task

  def control_timestep(self):
    return self._environment.control_timestep() * self._act_every

  def reset(self):
    self._timestep = self._environment.reset()
    self.control_steps = 0
    return self._with_world_command(self._timestep)

  def _with_world_command(self, timestep):
    return timestep._replace(observation=observations.with_world_command(timestep.observation))

  def step(self, action):
    if self._timestep is None or self._timestep.last():
      return self.reset()
    total, discount = 0.0, 1.0
    for self.control_steps in range(1, self._act_every + 1):
      control = primitives.compose(self._primitives.actions(self._timestep.observation), action)
      self._timestep = self._environment.step(control)
      total += self._timestep.reward
      discount *= self._timestep.discount
      if self._timestep.last():
        break
    return self._with_world_command(
        self._timestep._replace(reward=total / self.control_steps, discount=discount))

  def observation_spec(self):
    return dict(self._environment.observation_spec(),
                world_command=specs.Array((2,), np.float64, name='world_command'))

  def action_spec(self):
    k = len(self._primitives)
    return specs.BoundedArray((2,), np.float64, minimum=[0.0, 0.0], maximum=[float(k), 1.0],
                              name='choice_and_scale')

  def close(self):
    self._environment.close()


def make_environment(domain, task, task_kwargs, seed, stacked, act_every, index):
  """Environment `index` of a run, wrapped so that its action selects and scales a primitive."""
  return SelectorEnvironment(environments.make_environment(domain, task, task_kwargs, seed, index),
                             stacked, act_every)


def info(environment):
  """`environments.command_velocity`, and the control steps the last selector action took."""
  return dict(environments.command_velocity(environment),
              control_steps=environment.control_steps)
