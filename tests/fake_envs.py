"""Tiny dm_env environments for testing the agent stack in seconds."""

import dm_env
from dm_env import specs
import numpy as np


class CountingEnv(dm_env.Environment):
  """Episodes of `length` steps; reward = step index; optional termination at `terminate_at`."""

  def __init__(self, length=3, terminate_at=None):
    self._length, self._terminate_at = length, terminate_at
    self._t = 0
    self._done = True

  def reset(self):
    self._t, self._done = 0, False
    return dm_env.restart({'t': np.array([0.0])})

  def step(self, action):
    if self._done:  # dm_env: the step after LAST starts a new episode, ignoring the action.
      return self.reset()
    self._t += 1
    self._done = self._t >= self._length or self._t == self._terminate_at
    obs = {'t': np.array([float(self._t)])}
    if self._terminate_at is not None and self._t == self._terminate_at:
      return dm_env.termination(float(self._t), obs)
    if self._t >= self._length:
      return dm_env.truncation(float(self._t), obs)
    return dm_env.transition(float(self._t), obs)

  def observation_spec(self):
    return {'t': specs.Array((1,), np.float64, 't')}

  def action_spec(self):
    return specs.BoundedArray((1,), np.float64, -1.0, 1.0, 'action')


class ReachEnv(dm_env.Environment):
  """Move a point on a line to a target: obs (position, target), action = velocity.

  Reward per step is max(0, 1 - |position - target|); episodes last 20 steps. A random policy
  scores about 9.5; one that moves to the target and stays about 19.
  """

  def __init__(self, seed=0):
    self._random = np.random.RandomState(seed)
    self._t = 0

  def reset(self):
    self._t = 0
    self._done = False
    self._position = self._random.uniform(-1, 1)
    self._target = self._random.uniform(-1, 1)
    return dm_env.restart(self._observation())

  def _observation(self):
    return {'state': np.array([self._position, self._target])}

  def step(self, action):
    if self._done:
      return self.reset()
    self._t += 1
    self._done = self._t >= 20
    self._position = float(np.clip(self._position + 0.25 * np.clip(action[0], -1, 1), -1, 1))
    reward = max(0.0, 1 - abs(self._position - self._target))
    if self._t >= 20:
      return dm_env.truncation(reward, self._observation())
    return dm_env.transition(reward, self._observation())

  def observation_spec(self):
    return {'state': specs.Array((2,), np.float64, 'state')}

  def action_spec(self):
    return specs.BoundedArray((1,), np.float64, -1.0, 1.0, 'action')


def make_reach(index):
  return ReachEnv(seed=index)
