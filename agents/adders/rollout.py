"""An adder that fills a fixed-length buffer of batched on-policy experience."""

import dm_env
import numpy as np

from agents import core


class RolloutAdder(core.Adder):
  """Stores `length` batched steps: observation, action, log-prob, reward, discount, masks.

  A step whose input timestep was LAST only made the environment reset: it is stored with
  `valid = 0`, so the learner can skip it, and it ends the preceding episode's advantage trace.
  """

  def __init__(self, length):
    self.length = length
    self._step_types = None
    self.bootstrap_observation = None
    self.reset()

  def reset(self):
    self._rows = []

  def add_first(self, timestep):
    self._step_types = np.asarray(timestep.step_type)

  def add(self, action, next_timestep, extras=None):
    extras = extras or {}
    next_step_type = np.asarray(next_timestep.step_type)
    self._rows.append({
        'observation': extras['observation'],
        'action': np.asarray(action, dtype=np.float32),
        'log_prob': extras['log_prob'],
        'reward': np.asarray(next_timestep.reward, dtype=np.float32),
        'discount': np.asarray(next_timestep.discount, dtype=np.float32),
        'valid': (self._step_types != dm_env.StepType.LAST).astype(np.float32),
        'next_last': (next_step_type == dm_env.StepType.LAST).astype(np.float32),
    })
    self._step_types = next_step_type
    # The observation after the last stored step; the learner bootstraps from its value.
    self.bootstrap_observation = extras['next_observation']

  def is_full(self):
    return len(self._rows) >= self.length

  def __len__(self):
    return len(self._rows)

  def rollout(self):
    """Returns the buffer as a dict of [time, batch, ...] arrays."""
    data = {k: np.stack([row[k] for row in self._rows]) for k in self._rows[0]}
    data['bootstrap_observation'] = self.bootstrap_observation
    return data
