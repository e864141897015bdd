"""The interfaces the agent stack is built from, after Acme's `acme/core.py`.

An `Actor` turns observations into actions and hands experience to an `Adder`. A `Learner` turns
experience into weights and serves them as a `VariableSource`. Actors never hold a learner: they
pull weights through the variable source, so the same classes run in one process or several.
"""

import abc


class VariableSource(abc.ABC):
  """Something that serves named variables (network weights) to actors."""

  @abc.abstractmethod
  def get_variables(self, names):
    """Returns a list with the current value of each named variable collection."""


class Adder(abc.ABC):
  """Receives experience from an actor and writes it where a learner will read it."""

  @abc.abstractmethod
  def add_first(self, timestep):
    """Records the first timestep of an episode (or of a batch of episodes)."""

  @abc.abstractmethod
  def add(self, action, next_timestep, extras=None):
    """Records an action, the timestep it led to, and actor extras (log-probs, values...)."""

  def reset(self):
    """Discards buffered experience."""


class Actor(abc.ABC):
  """Acts in an environment."""

  @abc.abstractmethod
  def select_action(self, observation):
    """Returns an action for `observation`."""

  @abc.abstractmethod
  def observe_first(self, timestep):
    """Observes the first timestep of an episode."""

  @abc.abstractmethod
  def observe(self, action, next_timestep):
    """Observes the action taken and the timestep that followed."""

  @abc.abstractmethod
  def update(self, wait=False):
    """Pulls fresh weights from the variable source."""


class Learner(VariableSource):
  """Improves weights from experience."""

  @abc.abstractmethod
  def step(self):
    """Performs one update; returns a dict of metrics to log."""

  @abc.abstractmethod
  def save(self):
    """Returns the learner's full state as a dict of tensors and plain values."""

  @abc.abstractmethod
  def restore(self, state):
    """Restores a state returned by `save`."""
