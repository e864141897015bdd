"""An actor and a learner in one process, after Acme's single-process `Agent`."""

from concurrent import futures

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

  def finish(self):
    """Waits for learning still in flight: none here, every update ends within `update`."""


class OverlappingAgent(Agent):
  """An on-policy Agent whose learner updates on one rollout while the actor collects the next.

  The learner runs in a background thread (torch's kernels release the GIL, and so does the
  physics of a RolloutEnvironment), so a core that would sit idle during the update steps the
  environments instead. The price is a policy lag of one update: rollout k+1 is collected with
  the weights from before update k, and the update on it starts from the weights after update k.
  The learner's importance ratio is taken against the log-probabilities the actor stored, so the
  objective stays the one for the policy that acted. Where the threads run does not change the
  numbers: the actor pulls weights at the same points whatever the timing.

  Call `finish()` before saving the learner: it waits for the update in flight.
  """

  def __init__(self, actor, learner, adder, on_update=None):
    super().__init__(actor, learner, adder, on_update)
    self._executor = futures.ThreadPoolExecutor(1, thread_name_prefix='learner')
    self._pending = None

  def update(self, wait=False):
    if not self._adder.is_full():
      return
    self._finish_pending()  # Update k ends (and is logged) before update k+1 may start.
    rollout = self._adder.rollout()
    self._adder.reset()
    self._pending = self._executor.submit(self._learner.step, rollout)

  def _finish_pending(self):
    if self._pending is None:
      return
    pending, self._pending = self._pending, None
    metrics = pending.result()  # Re-raises what the learner raised.
    self._actor.update()
    if self._on_update is not None:
      self._on_update(metrics)

  def finish(self):
    """Waits for the update in flight, logs it, and stops the learner's thread."""
    try:
      self._finish_pending()
    finally:
      self._executor.shutdown(wait=True)
