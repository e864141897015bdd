"""What a loaded policy runs through: `PolicyFunction` (a network as `time_step -> action`) and the
wrappers that give it the command it was trained on (`StopAtGoal`, `GoalVelocity`,
`FixedHeading`) or its own previous action (`PreviousAction`)."""

import math

import numpy as np
import torch

from agents.envs import observations


class PolicyFunction:
  """A deterministic policy: `time_step -> action` (a float64 numpy array within [-1, 1])."""

  def __init__(self, policy, metadata):
    self.policy = policy.eval()
    self.metadata = metadata
    self.obs_keys = policy.config.obs_keys
    self.action_size = policy.config.action_dim

  @torch.no_grad()
  def actions(self, observation):
    """Deterministic actions for an observation dict (batched or not)."""
    flat = torch.from_numpy(observations.flatten(observation, self.obs_keys))
    return np.clip(self.policy(flat).numpy().astype(np.float64), -1.0, 1.0)

  def __call__(self, time_step):
    return self.actions(time_step.observation)


class StopAtGoal:
  """Runs a policy that walks along a unit heading command on goto.

  It gives `policy` the unit vector to the goal as its command, and stands still (zero action)
  within `radius` of the goal: no such policy ever learned how to stop.
  """

  def __init__(self, policy, radius):
    self.policy = policy
    self.radius = float(radius)
    self.metadata = policy.metadata
    self._zero = np.zeros(policy.action_size)

  @property
  def label(self):
    return f'stop at goal ({self.radius:g} m)'

  def __call__(self, time_step):
    observation = time_step.observation
    command = np.asarray(observation['command'], np.float64)
    length = np.linalg.norm(command)
    if length <= self.radius:
      return self._zero.copy()
    return self.policy.actions(dict(observation, command=command / length))


class GoalVelocity:
  """Runs a policy that follows a velocity command (the joystick task's) on goto.

  Its command is the velocity towards the goal, as a share of the top speed: full speed farther
  than `slow_distance` from the goal, slowing in proportion nearer, and zero within `radius`.
  The policy itself stops and stands there: a zero command is one it was trained on.
  """

  def __init__(self, policy, radius, slow_distance):
    self.policy = policy
    self.radius = float(radius)
    self.slow_distance = float(slow_distance)
    self.metadata = policy.metadata

  @property
  def label(self):
    return f'velocity to goal (stop within {self.radius:g} m, slow within {self.slow_distance:g} m)'

  def __call__(self, time_step):
    return self.actions(time_step.observation)

  def observation(self, observation):
    """`observation` (the goto task's, batched or not) with the velocity command."""
    command = np.asarray(observation['command'], np.float64)
    distance = np.linalg.norm(command, axis=-1, keepdims=True)
    share = np.where(distance <= self.radius, 0.0,
                     np.minimum(1.0, distance / self.slow_distance) / np.maximum(distance, 1e-9))
    return dict(observation, command=command * share)

  def actions(self, observation):
    return self.policy.actions(self.observation(observation))


class FixedHeading:
  """Runs a policy that walks along a unit heading command as a primitive of one world heading.

  Its command is always `heading`'s unit vector in the torso's yaw frame, whatever the task's
  command says, so it walks along that heading inside any task, as a primitive does.
  """

  def __init__(self, policy, heading):
    self.policy = policy
    self.heading = float(heading)
    self.metadata = policy.metadata
    self._direction = np.array([math.cos(self.heading), math.sin(self.heading)])

  @property
  def label(self):
    return f'fixed heading ({math.degrees(self.heading):g} degrees)'

  def observation(self, observation):
    """`observation` with this primitive's command (batched or not)."""
    return observations.with_heading_command(observation, self._direction)

  def actions(self, observation):
    return self.policy.actions(self.observation(observation))

  def __call__(self, time_step):
    return self.actions(time_step.observation)


def without_fixed_heading(policy):
  """The policy a FixedHeading runs (the policy itself if it is none)."""
  return policy.policy if isinstance(policy, FixedHeading) else policy


PREVIOUS_ACTION = 'previous_action'


class PreviousAction:
  """Feeds a policy its own previous action (zeros when an episode starts) as the input
  'previous_action'.

  A network distilled from a planner needs it: the planner's action depends on the plan it is in
  the middle of (the phase of its gait), which the observation alone does not show.
  """

  label = 'previous action fed back'

  def __init__(self, policy, action_size):
    self.policy = policy
    self.metadata = policy.metadata
    self._previous = np.zeros(action_size)

  def __call__(self, time_step):
    if time_step.first():
      self._previous = np.zeros_like(self._previous)
    observation = dict(time_step.observation, **{PREVIOUS_ACTION: self._previous})
    action = self.policy(time_step._replace(observation=observation))
    self._previous = np.array(action, np.float64)
    return action


def network_of(policy):
  """The network (torch module) a loaded policy runs, through its wrappers; None if it runs no
  single one (a selector, a stack of primitives)."""
  while isinstance(policy, (StopAtGoal, GoalVelocity, PreviousAction, FixedHeading)):
    policy = policy.policy
  network = getattr(policy, 'policy', None) if isinstance(policy, PolicyFunction) else None
  return network if isinstance(network, torch.nn.Module) else None


def wrappers(policy):
  """The labels of the wrappers around a loaded policy, outermost first (for reports)."""
  labels = []
  while isinstance(policy, (StopAtGoal, GoalVelocity, PreviousAction, FixedHeading)):
    labels.append(policy.label)
    policy = policy.policy
  return labels
