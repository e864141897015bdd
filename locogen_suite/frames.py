"""The torso's frames: world-plane vectors in and out of the yaw frame, and the torso's pose
from batches of qpos (rollouts return states, not body poses), as MuJoCo forms it."""

import math

import numpy as np


def _yaw_axis(orientation, epsilon=0.0):
  """(cos, sin) of the yaw: the torso's x-axis projected on the plane, normalised.

  `orientation` is a flattened (row-major) rotation matrix, or a batch of them. With `epsilon`
  the norm is `sqrt(cos^2 + sin^2) + epsilon`, else a zero norm counts as 1. One matrix is done
  in float arithmetic: the observations need it at every step, and numpy would cost 10x more.
  """
  if np.ndim(orientation) == 1:
    cos, sin = float(orientation[0]), float(orientation[3])
    norm = math.sqrt(cos * cos + sin * sin) + epsilon if epsilon else math.hypot(cos, sin) or 1.0
    return cos / norm, sin / norm
  orientation = np.asarray(orientation)
  cos, sin = orientation[..., 0], orientation[..., 3]
  if epsilon:
    norm = np.sqrt(cos * cos + sin * sin) + epsilon
  else:
    norm = np.hypot(cos, sin)
    norm = np.where(norm > 0, norm, 1.0)
  return cos / norm, sin / norm


def _rotate(cos, sin, vector):
  """Rotates `vector`s (x, y) by the angle whose cosine and sine are given (batched or not)."""
  if isinstance(cos, float):
    x, y = vector
    return np.array([cos * x - sin * y, sin * x + cos * y])
  vector = np.asarray(vector, np.float64)
  x, y = vector[..., 0], vector[..., 1]
  return np.stack([cos * x - sin * y, sin * x + cos * y], -1)


def to_yaw_frame(orientation, vector):
  """Rotates world-plane `vector`s into the yaw frame of torso `orientation`s (batched or not)."""
  cos, sin = _yaw_axis(orientation)
  return _rotate(cos, -sin, vector)


def from_yaw_frame(orientation, vector):
  """Rotates yaw-frame `vector`s (such as the `command` observation) back into the world plane.

  It inverts `to_yaw_frame`, and needs only the `torso_orientation` observation, so a policy can
  use it on any time step. Its norm carries 1e-9, as it did when the selector learned from it:
  its inputs stay bit for bit what they were in training.
  """
  cos, sin = _yaw_axis(orientation, epsilon=1e-9)
  return _rotate(cos, sin, vector)


def rollout_upright(qpos):
  """`Physics.torso_upright` for batches of qpos [..., nq], from the free joint's quaternion.

  Rollouts return states but no body poses. The world z-component of the torso's z-axis is
  entry (2, 2) of the rotation matrix of the normalised quaternion (w, x, y, z), as MuJoCo forms it.
  """
  w, x, y, z = (qpos[..., 3 + i] for i in range(4))
  return (w * w - x * x - y * y + z * z) / (w * w + x * x + y * y + z * z)


def _rotation_terms():
  """[16, 9]: entry e (row-major) of the rotation matrix of a unit quaternion q = (w, x, y, z) is
  identity_e + sum_ab terms[4a + b, e] q_a q_b."""
  w, x, y, z = range(4)
  entries = [((y, y, -2), (z, z, -2)), ((x, y, 2), (w, z, -2)), ((x, z, 2), (w, y, 2)),
             ((x, y, 2), (w, z, 2)), ((x, x, -2), (z, z, -2)), ((y, z, 2), (w, x, -2)),
             ((x, z, 2), (w, y, -2)), ((y, z, 2), (w, x, 2)), ((x, x, -2), (y, y, -2))]
  terms = np.zeros((16, 9))
  for entry, products in enumerate(entries):
    for a, b, weight in products:
      terms[4 * a + b, entry] = weight
  return terms


_ROTATION_TERMS = _rotation_terms()
_IDENTITY = np.eye(3).ravel()


def rollout_orientation(qpos):
  """`Physics.torso_orientation` for batches of qpos [..., nq]: the rotation matrix of the free
  joint's normalised quaternion (w, x, y, z), flattened row-major, as MuJoCo forms xmat.

  One matrix product of the quaternion's pairwise products, over their sum of squares (the
  normalisation), costs a third of forming the nine entries one by one.
  """
  quaternion = qpos[..., 3:7]
  products = (quaternion[..., :, None] * quaternion[..., None, :]).reshape(
      quaternion.shape[:-1] + (16,))
  return products @ _ROTATION_TERMS / products[..., ::5].sum(-1, keepdims=True) + _IDENTITY
