"""The loop that runs an actor in an environment, after Acme's `EnvironmentLoop`.

It knows only an `Actor` and a dm_env environment. A plain environment is treated as a batch of
one; a `BatchedEnvironment` steps many at once. Episode return, length and (when the environment
reports it in `info['speed']`) the mean speed along the command are logged at every episode end,
with steps/s, through the injected logger; totals go to the injected counter. An environment
whose one step spans several control steps (a selector's) reports them in
`info['control_steps']` and a mean reward per control step; returns, steps and episode lengths
are then counted in control steps.

`request_stop()` (what agents/run.py calls on Ctrl-C, SIGTERM and SIGHUP) makes every loop raise
KeyboardInterrupt at the start of its next step: between steps, where the learner, the
environments and the logs are consistent, rather than wherever the signal lands.
"""

import time

import dm_env
import numpy as np

from agents.envs import vector_env
from agents.utils import counting

_stop = {'requested': False, 'on_stop': None}


def request_stop(on_stop=None):
  """Asks every running loop to stop at its next step; `on_stop()` is called when one does."""
  _stop.update(requested=True, on_stop=on_stop)


def _stop_if_requested():
  if _stop['requested']:
    on_stop = _stop['on_stop']
    _stop.update(requested=False, on_stop=None)
    if on_stop is not None:
      on_stop()
    raise KeyboardInterrupt


class _BatchOfOne:
  """Presents a single dm_env environment as a batch of one."""

  def __init__(self, environment):
    self._environment = environment
    self.num_envs = 1
    self.info = {}

  def reset(self):
    return vector_env.stack_time_steps([self._environment.reset()])

  def step(self, actions):
    return vector_env.stack_time_steps([self._environment.step(actions[0])])


class EnvironmentLoop:
  """Runs `actor` in `environment`, calling `actor.update()` after every step."""

  def __init__(self, environment, actor, counter=None, logger=None, should_update=True):
    if not hasattr(environment, 'num_envs'):
      environment = _BatchOfOne(environment)
    self._environment = environment
    self._actor = actor
    self._counter = counter or counting.Counter()
    self._logger = logger
    self._should_update = should_update
    self._timestep = None

  def _start(self):
    n = self._environment.num_envs
    self._timestep = self._environment.reset()
    self._actor.observe_first(self._timestep)
    self._returns, self._lengths, self._speeds = np.zeros(n), np.zeros(n, int), np.zeros(n)

  def run(self, num_steps=None, num_episodes=None):
    """Runs until `num_steps` transitions or `num_episodes` episodes have been collected.

    Steps that only reset an environment are not counted. Returns the list of finished
    episodes' results (dicts of return, length and, when known, speed).
    """
    if num_steps is None and num_episodes is None:
      raise ValueError('Give num_steps or num_episodes.')
    if self._timestep is None:
      self._start()
    steps = episodes = 0
    results = []
    start = time.time()
    while ((num_steps is None or steps < num_steps) and
           (num_episodes is None or episodes < num_episodes)):
      _stop_if_requested()
      action = self._actor.select_action(self._timestep.observation)
      timestep = self._environment.step(action)
      self._actor.observe(action, timestep)
      if self._should_update:
        self._actor.update()

      moved = timestep.step_type != dm_env.StepType.FIRST
      info = self._environment.info
      control_steps = np.where(moved, info.get('control_steps', 1), 0)
      self._returns += np.where(moved, timestep.reward, 0.0) * control_steps
      self._lengths += control_steps
      if 'speed' in info:
        self._speeds += np.where(moved, info['speed'], 0.0) * control_steps
      new_steps = int(control_steps.sum())
      steps += new_steps
      counts = self._counter.increment(steps=new_steps)

      for i in np.flatnonzero(timestep.step_type == dm_env.StepType.LAST):
        result = {'episode_return': float(self._returns[i]),
                  'episode_length': int(self._lengths[i])}
        if 'speed' in self._environment.info:
          result['speed'] = float(self._speeds[i] / max(self._lengths[i], 1))
        results.append(result)
        episodes += 1
        counts = self._counter.increment(episodes=1)
        if self._logger is not None:
          elapsed = max(time.time() - start, 1e-9)
          self._logger.write(dict(result, steps_per_second=steps / elapsed, **counts))
        self._returns[i], self._lengths[i], self._speeds[i] = 0.0, 0, 0.0
      self._timestep = timestep
    return results
