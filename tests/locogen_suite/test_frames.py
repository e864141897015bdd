"""locogen_suite/frames.py: the yaw frame and the torso's pose from qpos, against MuJoCo's own
quaternion maths and rotations worked by hand."""

import mujoco
import numpy as np
import pytest

from locogen_suite import frames


def _quaternions(n, seed=0):
  q = np.random.default_rng(seed).normal(size=(n, 4))
  return q / np.linalg.norm(q, axis=1, keepdims=True)


def _mujoco_matrix(quaternion):
  matrix = np.empty(9)
  mujoco.mju_quat2Mat(matrix, quaternion / np.linalg.norm(quaternion))
  return matrix


def _yaw(angle):
  """The flattened rotation matrix of a torso turned by `angle` about z."""
  c, s = np.cos(angle), np.sin(angle)
  return np.array([c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0])


def test_the_rotation_terms_form_mujocos_matrix_of_a_unit_quaternion():
  terms = frames._rotation_terms()  # pylint: disable=protected-access
  for q in _quaternions(20):
    np.testing.assert_allclose(np.eye(3).ravel() + np.outer(q, q).ravel() @ terms,
                               _mujoco_matrix(q), atol=1e-12)


def test_rollout_orientation_and_upright_are_mujocos_for_unnormalised_quaternions():
  quaternions = _quaternions(12, seed=1) * np.linspace(0.5, 2.0, 12)[:, None]
  qpos = np.zeros((3, 4, 15))
  qpos[..., 3:7] = quaternions.reshape(3, 4, 4)
  orientation, upright = frames.rollout_orientation(qpos), frames.rollout_upright(qpos)
  assert orientation.shape == (3, 4, 9) and upright.shape == (3, 4)
  for index in np.ndindex(3, 4):
    expected = _mujoco_matrix(qpos[index][3:7])
    np.testing.assert_allclose(orientation[index], expected, atol=1e-12)
    assert upright[index] == pytest.approx(expected[8], abs=1e-12)


@pytest.mark.parametrize('batched', [False, True])
def test_the_yaw_frame_turns_with_the_torso_and_back(batched):
  angle = 0.5
  orientation = _yaw(angle)
  vector = np.array([1.0, 2.0])
  if batched:
    orientation, vector = np.stack([orientation] * 3), np.stack([vector] * 3)
  # Seen from a torso turned by +0.5 rad, a world vector is turned by -0.5.
  c, s = np.cos(angle), np.sin(angle)
  expected = np.array([c * 1.0 + s * 2.0, -s * 1.0 + c * 2.0])
  np.testing.assert_allclose(frames.to_yaw_frame(orientation, vector),
                             np.broadcast_to(expected, np.shape(vector)), atol=1e-12)
  np.testing.assert_allclose(frames.from_yaw_frame(orientation, frames.to_yaw_frame(
      orientation, vector)), vector, atol=1e-8)  # Its norm carries 1e-9.


def test_a_tilted_torso_uses_its_axis_projected_on_the_plane_and_a_vertical_one_counts_as_one():
  tilted = np.array([0.5, 0.0, np.sqrt(0.75), 0.0, 1.0, 0.0, -np.sqrt(0.75), 0.0, 0.5])
  np.testing.assert_allclose(frames.to_yaw_frame(tilted, (1.0, 0.0)), (1.0, 0.0), atol=1e-12)
  upright_x = np.array([0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0])  # x-axis straight up.
  for orientation in (upright_x, np.stack([upright_x, _yaw(0.0)])):
    rotated = frames.to_yaw_frame(orientation, (1.0, 0.0))
    assert np.all(np.isfinite(rotated))
  np.testing.assert_array_equal(frames.to_yaw_frame(upright_x, (1.0, 0.0)), (0.0, 0.0))
  np.testing.assert_array_equal(
      frames.to_yaw_frame(np.stack([upright_x, _yaw(0.0)]), np.array([[1.0, 0.0]] * 2)),
      [[0.0, 0.0], [1.0, 0.0]])


def test_from_yaw_frame_divides_by_the_norm_plus_1e_9():
  # A torso whose x-axis has a plane projection of length 0.5: the command (1, 0) maps to the
  # projected axis over 0.5 + 1e-9, exactly as the selector learnt it.
  orientation = np.array([0.3, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0, 0.0, 1.0])
  for batch in (orientation, orientation[None]):
    np.testing.assert_allclose(np.reshape(frames.from_yaw_frame(batch, (1.0, 0.0)), -1),
                               [0.3 / (0.5 + 1e-9), 0.4 / (0.5 + 1e-9)], rtol=1e-15)
