"""agents/environment_loop.py: what the loop counts, and when it stops."""

import numpy as np
import pytest

from agents import core
from agents import environment_loop
from agents.utils import counting
from tests import fake_envs


class RecordingActor(core.Actor):
  """Acts with zeros and records every call."""

  def __init__(self):
    self.calls = []

  def select_action(self, observation):
    self.calls.append('select')
    return np.zeros((len(observation['t']), 1))

  def observe_first(self, timestep):
    self.calls.append('first')

  def observe(self, action, next_timestep):
    self.calls.append(('observe', tuple(next_timestep.step_type)))

  def update(self, wait=False):
    self.calls.append('update')


def test_loop_counts_episodes_and_steps_and_skips_reset_steps():
  actor, counter = RecordingActor(), counting.Counter()
  loop = environment_loop.EnvironmentLoop(fake_envs.CountingEnv(length=3), actor, counter)
  results = loop.run(num_episodes=2)
  assert [r['episode_return'] for r in results] == [6.0, 6.0]  # 1 + 2 + 3.
  assert [r['episode_length'] for r in results] == [3, 3]
  # The step after LAST only resets: it is observed but not counted as a step.
  assert counter.get_counts() == {'steps': 6, 'episodes': 2}
  assert actor.calls.count('first') == 1
  step_types = [c[1][0] for c in actor.calls if isinstance(c, tuple)]
  assert step_types == [1, 1, 2, 0, 1, 1, 2]  # MID MID LAST FIRST MID MID LAST.
  assert actor.calls.count('update') == actor.calls.count('select')


def test_loop_stops_after_num_steps():
  counter = counting.Counter()
  loop = environment_loop.EnvironmentLoop(fake_envs.CountingEnv(length=10), RecordingActor(),
                                          counter)
  assert loop.run(num_steps=4) == []
  assert counter.get_counts()['steps'] == 4
  with pytest.raises(ValueError):
    loop.run()
