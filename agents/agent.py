"""An actor and a learner in one process, after Acme's single-process `Agent`."""

from agents import core


class Agent(core.Actor):
  """Acts with `actor` and steps `learner`, refreshing the actor after each update.

  On-policy: with a rollout `adder`, the learner steps when the adder holds a full rollout.
  Off-policy: with no adder, it steps after every environment step and decides itself how many
  updates are due; a step that made none returns empty metrics, and nothing more happens.
  `on_update(metrics)` is called after every learner step that updated (logging, checkpoints).
  """

  def __init__(self, actor, learner, adder=None, on_update=None):
    self._actor, self._learner, self._adder = actor, learner, adder
    self._on_update = on_update

  def select_action(self, observation):
    return self._actor.select_action(observation)

  def observe_first(self, timestep):
    self._actor.observe_first(timestep)

  def observe(self, action, next_timestep):
    self._actor.observe(action, next_timestep)

  def update(self, wait=False):
    if self._adder is not None and not self._adder.is_full():
      return
    metrics = self._learner.step()
    if metrics:
      self._actor.update()
      if self._on_update is not None:
        self._on_update(metrics)
