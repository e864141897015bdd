"""agents/policies/wrappers.py: the command wrappers StopAtGoal, GoalVelocity and PreviousAction,
and FixedHeading, whose primitives each see walk_pos_x's world turned."""

import math

import mujoco
import numpy as np
import pytest

from agents import networks
from agents import policies
from agents.envs import observations
from agents.methods import takeover
import locogen_suite
from locogen_suite import frames
from tests.agents.helpers import ant_policy as _ant_policy
from tests.agents.helpers import primitive_files_of_one_network  # pylint: disable=unused-import


def test_direction_policy_walks_at_the_goal_and_stops_inside_the_radius():
  function = _ant_policy(0)
  general = networks.GaussianPolicy(networks.NetworkConfig(
      function.obs_keys + ('command',), function.policy.config.obs_dim + 2, 8, hidden=(8,)))
  directed = policies.StopAtGoal(policies.PolicyFunction(general, {}), radius=0.5)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0, 'goal': (4, 3)})
  timestep = env.reset()
  unit = dict(timestep.observation, command=timestep.observation['command'] / 5.0)
  np.testing.assert_allclose(directed(timestep), directed.policy.actions(unit))
  env.physics.set_goal_position(env.physics.torso_position()[:2] + [0.3, 0.2])
  near = timestep._replace(observation=env.task.get_observation(env.physics))
  np.testing.assert_array_equal(directed(near), np.zeros(8))


class _Recorder:
  """A PolicyFunction stand-in that records the commands it is given."""
  metadata = {}
  action_size = 8

  def __init__(self):
    self.commands = []

  def actions(self, observation):
    self.commands.append(np.array(observation['command']))
    return np.zeros(8)


def _time_step(command):
  from dm_env import restart  # pylint: disable=g-import-not-at-top
  return restart({'command': np.array(command, np.float64)})


def test_goal_velocity_is_full_speed_far_slower_near_and_zero_at_the_goal():
  recorder = _Recorder()
  policy = policies.GoalVelocity(recorder, radius=0.5, slow_distance=2.0)
  for goal in [(6.0, 0.0), (0.0, -2.0), (1.0, 0.0), (0.3, 0.3), (0.0, 0.0)]:
    policy(_time_step(goal))
  far, edge, near, inside, at = recorder.commands
  np.testing.assert_allclose(far, (1.0, 0.0))
  np.testing.assert_allclose(edge, (0.0, -1.0))
  np.testing.assert_allclose(near, (0.5, 0.0))
  np.testing.assert_array_equal(inside, (0.0, 0.0))
  np.testing.assert_array_equal(at, (0.0, 0.0))


class _Echo:
  """A policy whose action is its 'previous_action' input plus one."""

  metadata = {}

  def __call__(self, time_step):
    return time_step.observation['previous_action'] + 1.0


def test_previous_action_is_fed_back_and_cleared_at_each_episode_start():
  import dm_env  # pylint: disable=g-import-not-at-top
  from agents import policies  # pylint: disable=g-import-not-at-top
  policy = policies.PreviousAction(_Echo(), action_size=2)
  first, mid = dm_env.restart({}), dm_env.transition(0.0, {})
  np.testing.assert_array_equal(policy(first), [1, 1])
  np.testing.assert_array_equal(policy(mid), [2, 2])
  np.testing.assert_array_equal(policy(mid), [3, 3])
  np.testing.assert_array_equal(policy(first), [1, 1])  # A new episode starts from zeros.


# ---------------------------------------------------------------------------------------------
# FixedHeading: one network for the four primitives (the takeover method).

def _turned(qpos, qvel, angle):
  """The state turned by `angle` about the world's vertical through the origin."""
  qpos, qvel = qpos.copy(), qvel.copy()
  c, s = math.cos(angle), math.sin(angle)
  turn = np.array([[c, -s], [s, c]])
  qpos[:2] = turn @ qpos[:2]
  quaternion = np.empty(4)
  mujoco.mju_mulQuat(quaternion, np.array([math.cos(angle / 2), 0, 0, math.sin(angle / 2)]),
                     qpos[3:7])
  qpos[3:7] = quaternion
  qvel[:2] = turn @ qvel[:2]  # The free joint's linear velocity is the world's; the angular, the body's.
  return qpos, qvel


@pytest.mark.parametrize('task', ['walk_neg_x', 'walk_pos_y', 'walk_neg_y'])
def test_each_primitive_is_walk_pos_x_in_a_turned_world(primitive_files, task):
  """The files differ only in their heading: from a turned state each sees what +x sees, and the
  turned physics stays the turned copy of +x's."""
  angle = locogen_suite.HEADINGS[task]
  pos_x = policies.load_policy(primitive_files['walk_pos_x'])
  other = policies.load_policy(primitive_files[task])
  env_x = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 2})
  env_t = locogen_suite.load('locogen_ant', task, task_kwargs={'random': 2})
  step_x = env_x.reset()
  env_t.reset()
  for t in range(40):
    with env_t.physics.reset_context():
      qpos, qvel = _turned(env_x.physics.data.qpos, env_x.physics.data.qvel, angle)
      env_t.physics.data.qpos[:], env_t.physics.data.qvel[:] = qpos, qvel
    step_t = env_t.task.get_observation(env_t.physics)
    seen_x = observations.flatten(pos_x.observation(step_x.observation), takeover.KEYS)
    seen_t = observations.flatten(other.observation(step_t), takeover.KEYS)
    np.testing.assert_allclose(seen_t, seen_x, rtol=0, atol=1e-5)
    np.testing.assert_allclose(env_t.task.get_reward(env_t.physics),
                               env_x.task.get_reward(env_x.physics), rtol=0, atol=1e-9)
    # The two files hold one network: the same inputs, the same actions.
    np.testing.assert_allclose(other.actions(step_t), pos_x.actions(step_x.observation),
                               rtol=0, atol=1e-5)
    step_x = env_x.step(pos_x(step_x))


def test_the_turned_physics_is_the_turned_copy(primitive_files):
  """MuJoCo's Ant is the same Ant turned: the same actions from turned states stay turned."""
  env_x = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 4})
  env_y = locogen_suite.load('locogen_ant', 'walk_pos_y', task_kwargs={'random': 4})
  env_x.reset()
  env_y.reset()
  with env_y.physics.reset_context():
    qpos, qvel = _turned(env_x.physics.data.qpos, env_x.physics.data.qvel, np.pi / 2)
    env_y.physics.data.qpos[:], env_y.physics.data.qvel[:] = qpos, qvel
  actions = np.random.RandomState(0).uniform(-1, 1, (30, 8))
  for action in actions:
    env_x.step(action)
    env_y.step(action)
  qpos, qvel = _turned(env_x.physics.data.qpos, env_x.physics.data.qvel, np.pi / 2)
  np.testing.assert_allclose(env_y.physics.data.qpos, qpos, atol=1e-6)
  np.testing.assert_allclose(env_y.physics.data.qvel, qvel, atol=1e-5)


def test_a_primitive_walks_its_own_heading_whatever_the_task_commands(primitive_files):
  pos_y = policies.load_policy(primitive_files['walk_pos_y'])
  assert isinstance(pos_y, policies.FixedHeading) and pos_y.heading == np.pi / 2
  assert policies.wrappers(pos_y) == ['fixed heading (90 degrees)']
  goto = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0}).reset()
  # The goal's command and any other give the same action: the network sees +y's.
  elsewhere = dict(goto.observation, command=np.array([0.3, -4.0]))
  np.testing.assert_array_equal(pos_y.actions(elsewhere), pos_y.actions(goto.observation))
  along_y = frames.to_yaw_frame(goto.observation['torso_orientation'], (0.0, 1.0))
  np.testing.assert_allclose(pos_y.observation(goto.observation)['command'], along_y)
