"""Observation helpers shared by networks, actors and the torch-free primitives (a leaf module)."""

import numpy as np

from locogen_suite import locogen_ant


def flatten(observation, keys):
  """Concatenates the `keys` of a (possibly batched) observation dict into one float32 array."""
  parts = [np.asarray(observation[k], dtype=np.float32) for k in keys]
  if parts[0].ndim <= 1:
    return np.concatenate([p.reshape(-1) for p in parts])
  return np.concatenate([p.reshape(p.shape[0], -1) for p in parts], axis=-1)


def with_world_command(observation):
  """`observation` plus 'world_command': the egocentric command rotated into the world frame.

  The primitives walk along world directions, so this is what a policy over them chooses from; an
  MLP would otherwise have to learn the product of the torso's rotation and the command. It needs
  the observation alone, so it works on any stock goto time step.
  """
  world = locogen_ant.from_yaw_frame(observation['torso_orientation'], observation['command'])
  return dict(observation, world_command=world)
