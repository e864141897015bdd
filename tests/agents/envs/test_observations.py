"""agents/envs/observations.py: the world-frame command, and inputs that no heading changes."""

import numpy as np

from agents.envs import observations
import locogen_suite


def test_world_command_is_the_goal_vector_in_the_world_frame():
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 2})
  timestep = env.reset()
  for _ in range(30):  # Turn and tilt the torso a little.
    timestep = env.step(np.random.RandomState(0).uniform(-1, 1, 8))
  observation = observations.with_world_command(timestep.observation)
  np.testing.assert_allclose(observation['world_command'], env.physics.goal_vector(), atol=1e-6)
  batch = observations.with_world_command({k: np.stack([v, v]) for k, v in
                                         timestep.observation.items()})
  assert batch['world_command'].shape == (2, 2)


def _turned(env, yaw):
  """Turns the Ant (pose and world-frame velocity) by `yaw` about the world's z axis."""
  data = env.physics.data
  w, x, y, z = data.qpos[3:7]
  c, s = np.cos(yaw / 2), np.sin(yaw / 2)
  data.qpos[3:7] = c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w
  data.qpos[:2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]] @ data.qpos[:2]
  data.qvel[:2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]] @ data.qvel[:2]
  env.physics.forward()


def test_yaw_invariant_inputs_are_the_same_along_every_heading():
  from agents.envs import observations  # pylint: disable=g-import-not-at-top
  keys = ('joint_angles', 'joint_velocities', 'torso_height', 'torso_gravity', 'torso_velocity',
          'torso_angular_velocity', 'command')
  rng = np.random.default_rng(0)
  env = locogen_suite.load('locogen_ant', 'walk', task_kwargs={'heading': 0.3, 'random': 0})
  timestep = env.reset()
  for _ in range(10):
    timestep = env.step(rng.uniform(-1, 1, 8))
  before = observations.flatten(timestep.observation, keys)
  state = env.physics.get_state().copy()
  turned = locogen_suite.load('locogen_ant', 'walk', task_kwargs={'heading': 0.3 + 1.1,
                                                                  'random': 0})
  turned.reset()
  turned.physics.set_state(state)
  _turned(turned, 1.1)
  after = observations.flatten(turned.task.get_observation(turned.physics), keys)
  np.testing.assert_allclose(after, before, atol=1e-5)
  # The whole orientation does tell the two apart.
  assert not np.allclose(timestep.observation['torso_orientation'],
                         turned.task.get_observation(turned.physics)['torso_orientation'])
  assert observations.size(env.observation_spec(), keys) == len(before)
