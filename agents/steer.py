"""`steer`: a scripted controller over the walking primitives, with no learning.

It walks with the primitive whose heading is closest to the goal's direction, and does nothing
(zero action) inside the goal radius. It is the reference that shows what learning adds.
"""

import math

import numpy as np

from agents import primitives as primitives_lib
from agents.primitives import PRIMITIVE_HEADINGS


def goal_heading(observation):
  """The goal's world heading, from the egocentric `command` and the torso's orientation."""
  x, y = primitives_lib.with_world_command(observation)['world_command']
  return math.atan2(y, x)


def _angle_between(a, b):
  return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


class Steer:
  """`policy(time_step) -> action` for goto, from primitives `{task name: policy}`."""

  def __init__(self, primitives, goal_radius=0.5, action_size=8, metadata=None):
    unknown = set(primitives) - set(PRIMITIVE_HEADINGS)
    if unknown or not primitives:
      raise ValueError(f'Primitives must be some of {sorted(PRIMITIVE_HEADINGS)}, got '
                       f'{sorted(primitives)}.')
    self._primitives = dict(primitives)
    self._radius = goal_radius
    self._zero = np.zeros(action_size)
    self.metadata = dict(metadata or {})

  def choose(self, observation):
    """The primitive to run now, or None to stand still inside the goal radius."""
    if math.hypot(*observation['command']) <= self._radius:
      return None
    heading = goal_heading(observation)
    return min(self._primitives,
               key=lambda name: _angle_between(PRIMITIVE_HEADINGS[name], heading))

  def __call__(self, time_step):
    name = self.choose(time_step.observation)
    return self._zero.copy() if name is None else self._primitives[name](time_step)
