"""`steer`: a scripted controller over the walking primitives, with no learning.

It walks with the primitive whose heading is closest to the goal's direction, and does nothing
(zero action) inside the goal radius. It is the reference that shows what learning adds.
"""

import math

import numpy as np

from agents import policies
from agents.envs import environments
from agents.envs import observations
from agents.policies import primitives
from agents.utils import checkpointing
import locogen_suite

NAME = 'steer'
HELP = 'scripted: the primitive closest to the goal\'s direction (no training)'
TASKS = ('goto', 'walk')
PRESET = {}
KIND = 'steer'
CONTROLLERS = {'steer': 'goto_steer.pt'}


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
  policies.save(path, KIND, goal_radius=float(goal_radius),
                primitives=policies.references(path, primitive_paths),
                metadata=dict(metadata or {}))


def load(path, state):
  radius = policies.field(path, state, 'goal_radius', lambda v: policies.is_number(v) and v >= 0,
                          'a finite radius >= 0 (m)')
  metadata = policies.field(path, state, 'metadata', policies.is_dict, 'a dict', default={})
  referenced = policies.field(path, state, 'primitives', lambda v: isinstance(v, list) and v,
                              'a non-empty list of references')
  try:
    return Steer(policies.load_references(path, referenced), goal_radius=radius,
                 metadata=metadata)
  except ValueError as e:  # Primitives of tasks Steer has no heading for.
    if isinstance(e, checkpointing.CheckpointError):
      raise
    raise checkpointing.CheckpointError(f'{path!r} has invalid primitives: {e}') from None


POLICY_KINDS = {KIND: load}


def train(config, run, progress=True):
  """Nothing to learn: writes the controller's file, with the goto task's goal radius."""
  del progress
  facts = environments.task_facts(config.domain, 'goto')
  save(run.policy_path, policies.primitive_paths(config.primitives, primitives.PRIMITIVE_TASKS),
       goal_radius=facts.goal_radius, metadata={'task': config.task, 'agent': NAME})
  return run.policy_path
