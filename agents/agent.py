"""An actor and a learner in one process, after Acme's single-process `Agent`."""

from agents import core


class Agent(core.Actor):
  """Acts with `actor`; when `adder` holds a full rollout, steps `learner` and refreshes the actor.

  `on_update(metrics)` is called after every learner step (logging, checkpointing).
  """

  def __init__(self, actor, learner, adder, on_update=None):
    self._actor, self._learner, self._adder = actor, learner, adder
    self._on_update = on_update

  def select_action(self, observation):
    return self._actor.select_action(observation)

  def observe_first(self, timestep):
    self._actor.observe_first(timestep)

  def observe(self, action, next_timestep):
    self._actor.observe(action, next_timestep)

  def update(self, wait=False):
    if self._adder.is_full():
      metrics = self._learner.step()
      self._actor.update()
      if self._on_update is not None:
        self._on_update(metrics)
