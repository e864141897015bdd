"""Adders that wrap another adder, as Acme composes them: shaping rewards, recording pairs.

Each sees, with every action, the time step the action was chosen on, and passes the experience
on to the adder it wraps. A row whose input time step was LAST only reset its environment: its
action was ignored, so it is neither shaped meaningfully nor recorded.
"""

import dm_env
import numpy as np

from agents import core


class Wrapper(core.Adder):
  """Passes everything on to `adder`; subclasses change what `add` passes."""

  def __init__(self, adder):
    self._adder = adder
    self._timestep = None

  def add_first(self, timestep):
    self._timestep = timestep
    self._adder.add_first(timestep)

  def add(self, action, next_timestep, extras=None):
    self._add(self._timestep, action, next_timestep, extras)
    self._timestep = next_timestep

  def _add(self, timestep, action, next_timestep, extras):
    del timestep
    self._adder.add(action, next_timestep, extras)

  def reset(self):
    self._adder.reset()

  def _valid(self, timestep):
    return np.asarray(timestep.step_type) != dm_env.StepType.LAST


class RewardShapingAdder(Wrapper):
  """Passes on r - cost(observation, action), where `cost` returns one value per row.

  `mean_cost` is the cost's mean over the last batch of valid rows. Loggers downstream of the
  environment loop still see the unshaped reward.
  """

  def __init__(self, adder, cost):
    super().__init__(adder)
    self._cost = cost
    self.mean_cost = float('nan')

  def _add(self, timestep, action, next_timestep, extras):
    cost = np.asarray(self._cost(timestep.observation, action), np.float64)
    valid = self._valid(timestep)
    if valid.any():
      self.mean_cost = float(np.mean(cost[valid]))
    self._adder.add(action, next_timestep._replace(reward=next_timestep.reward - cost), extras)


class RecordingAdder(Wrapper):
  """Records `pair(observation, action, extras) -> (inputs, targets)` rows, the latest `capacity`.

  Block-alternate training records a primitive's (state, action) pairs this way, for the general
  policy to regress onto.
  """

  def __init__(self, adder, pair, capacity):
    super().__init__(adder)
    self._pair, self._capacity = pair, capacity
    self._inputs, self._targets, self._count = [], [], 0

  def _add(self, timestep, action, next_timestep, extras):
    valid = self._valid(timestep)
    inputs, targets = self._pair(timestep.observation, action, extras)
    self._inputs.append(np.asarray(inputs, np.float32)[valid])
    self._targets.append(np.asarray(targets, np.float32)[valid])
    self._count += int(valid.sum())
    while self._count - len(self._inputs[0]) >= self._capacity:  # Drop what is no longer kept.
      self._count -= len(self._inputs.pop(0))
      self._targets.pop(0)
    self._adder.add(action, next_timestep, extras)

  def data(self):
    """The latest `capacity` (inputs, targets) pairs, as float32 arrays."""
    inputs, targets = np.concatenate(self._inputs), np.concatenate(self._targets)
    return inputs[-self._capacity:], targets[-self._capacity:]
