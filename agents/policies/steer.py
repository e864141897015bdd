"""The 'steer' kind: a scripted controller over the walking primitives, and its file.

It walks with the primitive whose heading is closest to the goal's direction, and does nothing
(zero action) inside the goal radius. The file holds no weights: the goal radius and references
to the primitive files; `--agent=steer` writes it.
"""

import math

import numpy as np

from agents.envs import observations
from agents.policies import file_format
from agents.policies import kinds
from agents.policies.fields import field, is_dict, is_number
from agents.utils import checkpointing
import locogen_suite

KIND = 'steer'


def goal_heading(observation):
  """The goal's world heading, from the egocentric `command` and the torso's orientation."""
  x, y = observations.with_world_command(observation)['world_command']
  return math.atan2(y, x)


def _angle_between(a, b):
  return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


class Steer:
  """`policy(time_step) -> action` for goto, from primitives `{task name: policy}`."""

  def __init__(self, primitive_policies, goal_radius=locogen_suite.GOAL_RADIUS, action_size=8,
               metadata=None):
    unknown = set(primitive_policies) - set(locogen_suite.HEADINGS)
    if unknown or not primitive_policies:
      raise ValueError(f'Primitives must be some of {sorted(locogen_suite.HEADINGS)}, got '
                       f'{sorted(primitive_policies)}.')
    self._primitives = dict(primitive_policies)
    self._radius = goal_radius
    self._zero = np.zeros(action_size)
    self.metadata = dict(metadata or {})

  def choose(self, observation):
    """The primitive to run now, or None to stand still inside the goal radius."""
    if math.hypot(*observation['command']) <= self._radius:
      return None
    heading = goal_heading(observation)
    return min(self._primitives,
               key=lambda name: _angle_between(locogen_suite.HEADINGS[name], heading))

  def __call__(self, time_step):
    name = self.choose(time_step.observation)
    return self._zero.copy() if name is None else self._primitives[name](time_step)


def save(path, primitive_paths, goal_radius, metadata=None):
  """Writes the controller's settings and references to its primitive files."""
  file_format.save(path, KIND, goal_radius=float(goal_radius),
                   primitives=file_format.references(path, primitive_paths),
                   metadata=dict(metadata or {}))


def load(path, state):
  radius = field(path, state, 'goal_radius', lambda v: is_number(v) and v >= 0,
                 'a finite radius >= 0 (m)')
  metadata = field(path, state, 'metadata', is_dict, 'a dict', default={})
  referenced = field(path, state, 'primitives', lambda v: isinstance(v, list) and v,
                     'a non-empty list of references')
  try:
    return Steer(file_format.load_references(path, referenced), goal_radius=radius,
                 metadata=metadata)
  except ValueError as e:  # Primitives of tasks Steer has no heading for.
    if isinstance(e, checkpointing.CheckpointError):
      raise
    raise checkpointing.CheckpointError(f'{path!r} has invalid primitives: {e}') from None


kinds.register(KIND, load)
