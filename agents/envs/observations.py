"""Observation helpers shared by networks, actors and the torch-free primitives (a leaf module)."""

import numpy as np

from locogen_suite import frames


def torso_gravity(observation):
  """The world's up axis in the torso's frame: the torso's tilt, without its yaw.

  It is the third row of the `torso_orientation` matrix. A policy that sees it in place of the
  whole matrix cannot tell which way the world is turned, so what it learns along one world
  heading holds along every other: every observation it has is then the same for all headings.
  """
  return np.asarray(observation['torso_orientation'])[..., 6:9]


# Inputs a policy may name that stock observations do not carry: {key: (size, function)}.
# `flatten` computes them from the observation when they are missing.
DERIVED = {'torso_gravity': (3, torso_gravity)}


def size(observation_spec, keys):
  """The flattened size of `keys`, derived ones included."""
  return int(sum(DERIVED[k][0] if k not in observation_spec and k in DERIVED
                 else np.prod(observation_spec[k].shape, dtype=int) for k in keys))


def _value(observation, key):
  if key not in observation and key in DERIVED:
    return DERIVED[key][1](observation)
  return observation[key]


def flatten(observation, keys):
  """Concatenates the `keys` of a (possibly batched) observation dict into one float32 array.

  Keys in DERIVED that the observation lacks are computed from it.
  """
  parts = [np.asarray(_value(observation, k), dtype=np.float32) for k in keys]
  if parts[0].ndim <= 1:
    return np.concatenate([p.reshape(-1) for p in parts])
  return np.concatenate([p.reshape(p.shape[0], -1) for p in parts], axis=-1)


def with_world_command(observation):
  """`observation` plus 'world_command': the egocentric command rotated into the world frame.

  The primitives walk along world directions, so this is what a policy over them chooses from; an
  MLP would otherwise have to learn the product of the torso's rotation and the command. It needs
  the observation alone, so it works on any stock goto time step.
  """
  world = frames.from_yaw_frame(observation['torso_orientation'], observation['command'])
  return dict(observation, world_command=world)


def with_heading_command(observation, direction):
  """`observation` whose `command` is the world unit vector `direction` (cos, sin) in the torso's
  yaw frame, as a walk task along that heading gives it (batched or not): what a primitive of a
  fixed heading sees whatever its task commands."""
  orientation = np.asarray(observation['torso_orientation'])
  direction = np.broadcast_to(direction, orientation.shape[:-1] + (2,))
  return dict(observation, command=frames.to_yaw_frame(orientation, direction))

