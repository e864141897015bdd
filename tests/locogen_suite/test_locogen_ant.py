"""locogen_suite/locogen_ant.py: what the Ant domain's rewards, commands and checks promise.

dm_control's SuiteTest (test_dm_control_conformance.py) already checks specs, reward ranges and
that the same seed gives the same trajectory; this file checks what is particular to the Ant.
Reference values are computed here from raw mjData and the task docstrings, not from the
Physics accessors under test. The joystick task, the start-state pools, walk's heading turns and
the rewards on batches of states have files of their own beside this one (test_locogen_ant_*.py).
"""

import copy
import functools
import math

from dm_control import suite
from dm_control.rl import control
from lxml import etree
import mujoco as mj
import numpy as np
import pytest

from agents.envs import vector_env
import locogen_suite
from locogen_suite import locogen_ant
# Skips where there is no EGL, and fails instead with LOCOGEN_REQUIRE_EGL=1 (as CI sets).
from tests.helpers import egl  # pylint: disable=unused-import

_DOMAIN = 'locogen_ant'
_TASKS = ('walk', 'walk_pos_x', 'walk_neg_x', 'walk_pos_y', 'walk_neg_y', 'goto')
# test_locogen_ant_joystick.py has the joystick's own tests, test_terrain.py the terrain tasks'.
_TERRAIN_TASKS = ('walk_rough', 'goto_rough', 'goto_obstacles')
_ALL_TASKS = _TASKS + ('joystick',) + _TERRAIN_TASKS
_WALK_HEADINGS = {'walk_pos_x': 0.0, 'walk_neg_x': math.pi, 'walk_pos_y': math.pi / 2,
                  'walk_neg_y': -math.pi / 2}
_GOAL_GEOMS = ('goal', 'goal_pole')
_UPRIGHT_COS = math.cos(math.radians(30))
_NUM_ACTIONS = 8


def _env(task_name, seed=0, **task_kwargs):
  return locogen_suite.load(_DOMAIN, task_name, task_kwargs={'random': seed, **task_kwargs})


def _quat(yaw=0.0, pitch=0.0):
  """Returns the quaternion of a rotation by `yaw` about world z after `pitch` about the body y."""
  q_yaw = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
  q_pitch = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
  quat = np.empty(4)
  mj.mju_mulQuat(quat, q_yaw, q_pitch)
  return quat


_UPSIDE_DOWN = np.array([0.0, 1.0, 0.0, 0.0])  # Half a turn about x: the torso's z-axis is -z.


def _pose(physics, xy=(0.0, 0.0), z=0.75, quat=(1.0, 0.0, 0.0, 0.0), velocity=(0.0, 0.0)):
  """Places the torso and gives it a horizontal velocity, everything else at rest; recomputes.

  `reset_context` is not used on purpose: mj_resetData would move the mocap goal back.
  """
  physics.data.qpos[:2] = xy
  physics.data.qpos[2] = z
  physics.data.qpos[3:7] = quat
  physics.data.qvel[:] = 0.0
  physics.data.qvel[:2] = velocity
  physics.forward()


def _set_goal(physics, xy):
  physics.named.data.mocap_pos['goal'][:2] = xy


def _torso(physics):
  """Returns the torso's (xy, yaw, horizontal velocity, z-axis z) read from raw mjData."""
  xmat = physics.named.data.xmat['torso'].reshape(3, 3)
  xy = physics.named.data.xpos['torso'][:2].copy()
  yaw = math.atan2(xmat[1, 0], xmat[0, 0])
  return xy, yaw, physics.named.data.qvel['root'][:2].copy(), xmat[2, 2]


def _rotate(vector, angle):
  c, s = math.cos(angle), math.sin(angle)
  return np.array([c * vector[0] - s * vector[1], s * vector[0] + c * vector[1]])


def _reference_upright(z):
  """Docstring: 1 while tilted less than 30 degrees, linearly down to 0 upside down."""
  return 1.0 if z >= _UPRIGHT_COS else max(0.0, (z + 1) / (_UPRIGHT_COS + 1))


def _reference_walk_reward(physics, heading, target_speed=3.0):
  """Walk's docstring: upright * (1 + 4 * move * straight) / 5."""
  _, _, velocity, z = _torso(physics)
  forward, sideways = _rotate(velocity, -heading)
  move = min(max(forward / target_speed, 0.0), 1.0)
  straight = 0.1 ** (sideways ** 2)  # Gaussian: 1 at 0, 0.1 at 1 m/s.
  return _reference_upright(z) * (1 + 4 * move * straight) / 5


def _reference_goto_reward(physics, goal, radius=0.5):
  """Goto's docstring: upright * (proximity + arrived * still + (1 - arrived) * approach) / 2."""
  xy, _, velocity, z = _torso(physics)
  vector = np.asarray(goal) - xy
  distance = np.linalg.norm(vector)
  towards = velocity @ vector / distance
  speed = np.linalg.norm(velocity)
  proximity = 1.0 if distance <= radius else max(0.0, 1 - (distance - radius) / 10)
  approach = min(max(towards / 1.5, 0.0), 1.0)
  still = 1.0 if speed <= 0.1 else 0.1 ** ((speed - 0.1) ** 2)
  arrived = 1.0 if distance <= radius else 0.1 ** (((distance - radius) / radius) ** 2)
  return _reference_upright(z) * (proximity + arrived * still + (1 - arrived) * approach) / 2


def _warning_counts(physics):
  return {name: physics.data.warning[getattr(mj.mjtWarning, name)].number
          for name in ('mjWARN_BADQPOS', 'mjWARN_BADQVEL', 'mjWARN_BADQACC')}


def test_the_domain_has_the_ten_documented_tasks():
  assert set(locogen_suite.TASKS_BY_DOMAIN[_DOMAIN]) == set(_ALL_TASKS)


# ---------------------------------------------------------------------------------------------
# The goal marker is never touched.


def _goal_geom_ids(physics):
  return [physics.model.name2id(name, 'geom') for name in _GOAL_GEOMS]


def _goal_contacts(physics, goal_ids):
  ncon = physics.data.ncon
  geoms = np.concatenate([physics.data.contact.geom1[:ncon], physics.data.contact.geom2[:ncon]])
  return int(np.isin(geoms, goal_ids).sum())


def _goto_physics(collidable_goal=False):
  """Returns goto's Physics; optionally with the goal's geoms made to collide, as a control."""
  xml_string, assets = locogen_ant.get_model_and_assets(goal=True)
  if collidable_goal:
    mjcf = etree.XML(xml_string)
    for name in _GOAL_GEOMS:
      geom = mjcf.find(f'.//geom[@name="{name}"]')
      geom.set('contype', '1')
      geom.set('conaffinity', '1')
    xml_string = etree.tostring(mjcf)
  return locogen_ant.Physics.from_xml_string(xml_string, assets)


def test_goal_geoms_have_no_collision_flags():
  physics = _env('goto').physics
  ids = _goal_geom_ids(physics)
  np.testing.assert_array_equal(physics.model.geom_contype[ids], 0)
  np.testing.assert_array_equal(physics.model.geom_conaffinity[ids], 0)


def _random_rollout_goal_contacts(physics, steps, goal_follows_torso, seed=0):
  """Random actions in goto, one physics step per control step; returns total goal contacts."""
  task = locogen_ant.Goto(goal_distance=(0.0, 1.5), random=seed)
  env = control.Environment(physics, task, n_sub_steps=1, time_limit=10)
  goal_ids = _goal_geom_ids(physics)
  rng = np.random.RandomState(seed)
  env.reset()
  contacts = 0
  for _ in range(steps):
    if goal_follows_torso:
      physics.set_goal_position(physics.torso_position()[:2])
    time_step = env.step(rng.uniform(-1, 1, _NUM_ACTIONS))
    contacts += _goal_contacts(physics, goal_ids)
    if time_step.last():
      env.reset()
  return contacts


@pytest.mark.parametrize('goal_follows_torso', [False, True], ids=['near_goal', 'goal_on_torso'])
def test_nothing_contacts_the_goal_under_random_actions(goal_follows_torso):
  assert _random_rollout_goal_contacts(_goto_physics(), 2500, goal_follows_torso) == 0


def test_goal_contact_check_would_see_a_collidable_goal():
  # The control for the test above: the same rollout with collidable goal geoms has contacts.
  assert _random_rollout_goal_contacts(_goto_physics(collidable_goal=True), 200, True) > 0


def _drop_on_goal(physics, goal_xy, steps=60):
  """Drops the ant from 1.5 m above the origin with the goal at `goal_xy`; returns its qpos."""
  env = control.Environment(physics, locogen_ant.Goto(goal=goal_xy, random=0), time_limit=10,
                            control_timestep=0.05)
  env.reset()
  _pose(physics, xy=(0.0, 0.0), z=1.5)
  goal_ids = _goal_geom_ids(physics)
  trajectory, contacts = [], 0
  for _ in range(steps):
    env.step(np.zeros(_NUM_ACTIONS))
    trajectory.append(physics.data.qpos.copy())
    contacts += _goal_contacts(physics, goal_ids)
  return np.array(trajectory), contacts


def test_ant_dropped_onto_the_goal_falls_through_it():
  on_goal, contacts = _drop_on_goal(_goto_physics(), (0.0, 0.0))
  far_from_goal, _ = _drop_on_goal(_goto_physics(), (30.0, 30.0))
  assert contacts == 0
  # The goal cannot change the dynamics in any way.
  np.testing.assert_array_equal(on_goal, far_from_goal)
  # The torso came down past the 1 m pole's top and rests on the floor, not on the marker.
  assert on_goal[-1, 2] < 0.9
  # Control: a collidable goal would have been hit.
  _, collidable_contacts = _drop_on_goal(_goto_physics(collidable_goal=True), (0.0, 0.0))
  assert collidable_contacts > 0


# ---------------------------------------------------------------------------------------------
# Rewards mean what they say.


@pytest.mark.parametrize('velocity', [(3.0, 0.0), (-3.0, 0.0), (0.0, 3.0), (0.0, -3.0)])
def test_walk_rewards_only_the_commanded_direction(velocity):
  heading_of_velocity = math.atan2(velocity[1], velocity[0])
  for task_name, heading in _WALK_HEADINGS.items():
    env = _env(task_name)
    env.reset()
    _pose(env.physics, velocity=velocity)
    reward = env.task.get_reward(env.physics)
    if math.isclose(math.cos(heading - heading_of_velocity), 1.0):
      assert reward > 0.99, task_name
    else:
      # Only the upright share (0.2) remains when the ant moves across or against the heading.
      assert reward <= 0.2 + 1e-9, task_name


def test_walk_reward_grows_with_speed_along_the_heading():
  env = _env('walk_pos_x')
  env.reset()
  values = []
  for speed in (0.0, 0.5, 1.5, 2.5, 3.0):
    _pose(env.physics, velocity=(speed, 0.0))
    values.append(env.task.get_reward(env.physics))
  assert values[0] == pytest.approx(0.2)
  assert values[-1] == pytest.approx(1.0)
  assert all(a < b for a, b in zip(values, values[1:])), values


def test_sideways_drift_lowers_the_walk_reward():
  env = _env('walk_pos_x')
  env.reset()
  def reward(drift):
    _pose(env.physics, velocity=(3.0, drift))
    return env.task.get_reward(env.physics)
  values = [reward(drift) for drift in (0.0, 0.25, 0.5, 1.0)]
  assert all(a > b for a, b in zip(values, values[1:])), values
  assert reward(0.5) == pytest.approx(reward(-0.5))
  assert reward(1.0) == pytest.approx((1 + 4 * 0.1) / 5)  # The drift factor is 0.1 at 1 m/s.


@pytest.mark.parametrize('margin', [0.25, 0.5, 2.0])
def test_the_drift_margin_is_the_sideways_speed_at_which_the_straight_term_is_a_tenth(margin):
  env = _env('walk_pos_x', drift_margin=margin)
  env.reset()
  def reward(drift):
    _pose(env.physics, velocity=(3.0, drift))
    return env.task.get_reward(env.physics)
  assert reward(0.0) == pytest.approx(1.0)
  assert reward(margin) == pytest.approx((1 + 4 * 0.1) / 5)
  assert reward(-margin / 2) == pytest.approx((1 + 4 * 0.1 ** 0.25) / 5)  # A gaussian in drift.
  # A batch of the state, as a MuJoCo batch and the planner score it, gets the same.
  physics = env.physics
  qpos, qvel = physics.data.qpos.copy(), physics.data.qvel.copy()
  batched = env.task.rollout_reward(qpos[None], qvel[None], physics.data.sensordata[None])
  assert batched[0] == pytest.approx(env.task.get_reward(physics))


@pytest.mark.parametrize('margin', [0, -1.0, float('nan'), float('inf'), 'wide', [0.5, 1.0]])
def test_a_drift_margin_that_is_not_a_positive_speed_is_refused(margin):
  with pytest.raises(ValueError, match='drift_margin must be'):
    _env('walk', drift_margin=margin)


def test_walk_reward_falls_with_tilt():
  env = _env('walk_pos_x')
  env.reset()
  def reward(tilt_degrees):
    _pose(env.physics, z=1.5, quat=_quat(pitch=math.radians(tilt_degrees)), velocity=(3.0, 0.0))
    return env.task.get_reward(env.physics)
  assert reward(20) == pytest.approx(1.0)  # Up to 30 degrees of tilt is free.
  assert 1.0 > reward(60) > reward(120) > reward(170) > 0.0
  assert reward(180) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize('task_name', _TASKS)
def test_upside_down_scores_nothing_and_ends_the_episode(task_name):
  env = _env(task_name)
  env.reset()
  heading = env.task.heading if task_name.startswith('walk') else 0.0
  velocity = 3.0 * np.array([math.cos(heading), math.sin(heading)])
  _pose(env.physics, z=1.5, quat=_UPSIDE_DOWN, velocity=velocity)
  assert env.task.get_reward(env.physics) == pytest.approx(0.0, abs=1e-9)
  assert env.task.get_termination(env.physics) == 0.0
  time_step = env.step(np.zeros(_NUM_ACTIONS))
  assert time_step.last()
  assert time_step.discount == 0.0
  assert time_step.reward < 0.05


@pytest.mark.parametrize('tilt_degrees, fallen', [(60, False), (120, True)])
def test_falling_past_horizontal_ends_the_episode(tilt_degrees, fallen):
  env = _env('walk_pos_x')
  env.reset()
  _pose(env.physics, z=1.5, quat=_quat(pitch=math.radians(tilt_degrees)))
  time_step = env.step(np.zeros(_NUM_ACTIONS))
  assert time_step.last() == fallen
  assert time_step.discount == (0.0 if fallen else 1.0)


def _goto_reward(env, torso_xy, goal, velocity=(0.0, 0.0)):
  _pose(env.physics, xy=torso_xy, velocity=velocity)
  env.physics.set_goal_position(goal)
  return env.task.get_reward(env.physics)


def test_goto_reward_is_highest_standing_still_at_the_goal():
  env = _env('goto')
  env.reset()
  at_goal_still = _goto_reward(env, (1.0, -2.0), (1.0, -2.0))
  at_goal_moving = _goto_reward(env, (1.0, -2.0), (1.0, -2.0), velocity=(1.0, 0.0))
  near_still = _goto_reward(env, (1.0, -2.0), (2.0, -2.0))
  far_still = _goto_reward(env, (1.0, -2.0), (6.0, -2.0))
  assert at_goal_still == pytest.approx(1.0)
  assert at_goal_still > at_goal_moving
  assert at_goal_still > near_still > far_still
  assert 0.0 < far_still < 0.5


def test_goto_approaching_scores_more_than_moving_away():
  env = _env('goto')
  env.reset()
  for speed in (0.5, 1.5):
    towards = _goto_reward(env, (0.0, 0.0), (5.0, 0.0), velocity=(speed, 0.0))
    away = _goto_reward(env, (0.0, 0.0), (5.0, 0.0), velocity=(-speed, 0.0))
    still = _goto_reward(env, (0.0, 0.0), (5.0, 0.0))
    assert towards > still >= away, speed
  # Across the goal direction neither helps nor hurts the approach term.
  assert (_goto_reward(env, (0.0, 0.0), (5.0, 0.0), velocity=(0.0, 1.5)) ==
          pytest.approx(_goto_reward(env, (0.0, 0.0), (5.0, 0.0))))


@pytest.mark.parametrize('task_name', _TASKS)
def test_rewards_follow_their_docstring_formulas_along_random_rollouts(task_name):
  env = _env(task_name, seed=3)
  rng = np.random.RandomState(3)
  time_step = env.reset()
  checked = 0
  for _ in range(150):
    time_step = env.step(rng.uniform(-1, 1, _NUM_ACTIONS))
    if time_step.first():  # A fall ended the last episode.
      continue
    if task_name == 'goto':
      expected = _reference_goto_reward(env.physics, env.physics.named.data.mocap_pos['goal'][:2])
    else:
      expected = _reference_walk_reward(env.physics, env.task.heading)
    assert time_step.reward == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert 0.0 <= time_step.reward <= 1.0
    checked += 1
  assert checked > 100


# ---------------------------------------------------------------------------------------------
# The fall cost.

def _tipped_over(env):
  with env.physics.reset_context():
    env.physics.data.qpos[3:7] = [0, 1, 0, 0]  # Upside down about x.


@pytest.mark.parametrize('fall_cost', [0.0, 25.0])
def test_the_step_that_falls_earns_minus_the_fall_cost(fall_cost):
  env = suite.load('locogen_ant', 'walk_neg_y', task_kwargs={'fall_cost': fall_cost, 'random': 0})
  env.reset()
  _tipped_over(env)
  step = env.step(np.zeros(8))
  assert step.last() and step.discount == 0
  assert step.reward == -fall_cost
  physics = env.physics
  batch = env.task.rollout_reward(physics.data.qpos[None], physics.data.qvel[None], None)
  np.testing.assert_allclose(batch, [-fall_cost])
  upright = suite.load('locogen_ant', 'walk_neg_y', task_kwargs={'fall_cost': fall_cost,
                                                                  'random': 0})
  upright.reset()
  assert upright.step(np.zeros(8)).reward > 0  # Upright, the reward is the plain one.


@pytest.mark.parametrize('fall_cost', [-1.0, float('nan'), 'high'])
def test_fall_cost_must_be_a_non_negative_number(fall_cost):
  with pytest.raises(ValueError, match='fall_cost'):
    suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'fall_cost': fall_cost})


# ---------------------------------------------------------------------------------------------
# The command.


@pytest.mark.parametrize('yaw', [0.0, 0.4, math.pi / 2, -2.5, math.pi])
@pytest.mark.parametrize('task_name', sorted(_WALK_HEADINGS))
def test_walk_command_is_the_heading_in_the_torso_yaw_frame(task_name, yaw):
  env = _env(task_name)
  env.reset()
  heading = _WALK_HEADINGS[task_name]
  expected = [math.cos(heading - yaw), math.sin(heading - yaw)]
  _pose(env.physics, quat=_quat(yaw=yaw))
  np.testing.assert_allclose(env.task.get_observation(env.physics)['command'], expected,
                             atol=1e-12)
  # Tilt does not change it: the command lives in the yaw frame, not the torso frame.
  _pose(env.physics, z=1.5, quat=_quat(yaw=yaw, pitch=0.5))
  np.testing.assert_allclose(env.task.get_observation(env.physics)['command'], expected,
                             atol=1e-12)


def test_walk_pos_x_command_points_forward_when_facing_x():
  env = _env('walk_pos_x')
  time_step = env.reset()
  _pose(env.physics)
  np.testing.assert_allclose(env.task.get_observation(env.physics)['command'], [1.0, 0.0],
                             atol=1e-12)
  assert np.linalg.norm(time_step.observation['command']) == pytest.approx(1.0)


@pytest.mark.parametrize('torso_xy, yaw, goal', [
    ((0.0, 0.0), 0.0, (3.0, 0.0)),
    ((0.0, 0.0), math.pi / 2, (3.0, 0.0)),
    ((1.0, 2.0), -0.7, (-4.0, 5.0)),
    ((-3.0, 1.0), 2.9, (2.5, -6.0)),
])
def test_goto_command_is_the_goal_vector_in_the_torso_yaw_frame(torso_xy, yaw, goal):
  env = _env('goto')
  env.reset()
  _pose(env.physics, xy=torso_xy, quat=_quat(yaw=yaw))
  env.physics.set_goal_position(goal)
  expected = _rotate(np.subtract(goal, torso_xy), -yaw)
  np.testing.assert_allclose(env.task.get_observation(env.physics)['command'], expected,
                             atol=1e-12)


@pytest.mark.parametrize('how', ['mocap_pos', 'set_goal_position'])
def test_moving_the_goal_mid_episode_retargets_the_next_step(how):
  unmoved, moved = _env('goto', goal=(3.0, 0.0)), _env('goto', goal=(3.0, 0.0))
  unmoved.reset()
  moved.reset()
  rng = np.random.RandomState(0)
  for _ in range(10):
    action = rng.uniform(-1, 1, _NUM_ACTIONS)
    unmoved.step(action)
    moved.step(action)
  new_goal = np.array([-2.0, 4.0])
  if how == 'mocap_pos':
    _set_goal(moved.physics, new_goal)
  else:
    moved.physics.set_goal_position(new_goal)
  action = rng.uniform(-1, 1, _NUM_ACTIONS)
  before, after = unmoved.step(action), moved.step(action)

  np.testing.assert_array_equal(unmoved.physics.data.qpos, moved.physics.data.qpos)
  np.testing.assert_array_equal(moved.physics.goal_position(), new_goal)
  xy, yaw, _, _ = _torso(moved.physics)
  np.testing.assert_allclose(after.observation['command'], _rotate(new_goal - xy, -yaw),
                             atol=1e-12)
  assert not np.allclose(after.observation['command'], before.observation['command'])
  assert after.reward == pytest.approx(_reference_goto_reward(moved.physics, new_goal))
  assert after.reward != pytest.approx(before.reward)


def test_a_new_episode_draws_a_new_goal_after_a_moved_one():
  env = _env('goto')
  env.reset()
  env.physics.set_goal_position((40.0, 40.0))
  env.reset()
  distance = np.linalg.norm(env.physics.goal_position())
  assert 1.0 <= distance <= 8.0


# ---------------------------------------------------------------------------------------------
# Observations.


def _proprioception(observation):
  return {key: value for key, value in observation.items() if key != 'command'}


def test_observation_keys_and_shapes_are_shared_by_every_task():
  specs = {}
  for task_name in _ALL_TASKS:
    env = _env(task_name)
    observation = env.reset().observation
    assert list(observation)[-1] == 'command'
    assert observation['command'].shape == (2,)
    specs[task_name] = [(key, value.shape, value.dtype)
                        for key, value in _proprioception(observation).items()]
    spec = env.observation_spec()
    assert list(spec) == list(observation)
    for key, value in observation.items():
      assert spec[key].shape == value.shape and spec[key].dtype == value.dtype
  first = specs[_TASKS[0]]
  assert len(first) == 6
  for task_name, spec in specs.items():
    assert spec == first, task_name


def test_observations_are_float64_copies():
  env = _env('goto')
  env.reset()
  observation = env.step(np.zeros(_NUM_ACTIONS)).observation
  kept = copy.deepcopy(observation)
  data = env.physics.data
  buffers = [data.qpos, data.qvel, data.xpos, data.xmat, data.sensordata, data.mocap_pos,
             data.ctrl]
  for key, value in observation.items():
    assert isinstance(value, np.ndarray) and value.dtype == np.float64, key
    assert not any(np.shares_memory(value, buffer) for buffer in buffers), key
    value[...] = 123.0  # Writing into an observation must not write into the simulation.
  assert env.physics.torso_position()[2] != 123.0
  observation = env.step(np.zeros(_NUM_ACTIONS)).observation
  new = env.step(np.ones(_NUM_ACTIONS)).observation
  for key in observation:
    assert not np.shares_memory(observation[key], new[key]), key
  assert not np.array_equal(kept['joint_velocities'], new['joint_velocities'])


def test_only_the_command_sees_the_goal():
  env = _env('goto')
  env.reset()
  env.step(np.zeros(_NUM_ACTIONS))
  before = env.task.get_observation(env.physics)
  env.physics.set_goal_position((-5.0, 5.0))
  after = env.task.get_observation(env.physics)
  for key, value in _proprioception(before).items():
    np.testing.assert_array_equal(value, after[key], err_msg=key)
  assert not np.allclose(before['command'], after['command'])


@pytest.mark.parametrize('yaw, pitch', [(math.pi / 2, 0.0), (-2.0, 0.0), (0.7, 0.5)])
def test_torso_velocities_are_observed_in_the_torso_frame(yaw, pitch):
  # With a yaw, a world-frame reading differs from the torso frame's; with a pitch, so does a
  # reading rotated by the yaw alone.
  env = _env('goto')
  env.reset()
  physics = env.physics
  _pose(physics, z=1.5, quat=_quat(yaw=yaw, pitch=pitch))
  torso_to_world = physics.named.data.xmat['torso'].reshape(3, 3)
  world_velocity = np.array([1.0, -0.5, 0.3])
  physics.data.qvel[:3] = world_velocity  # A free joint's linear velocity: world frame.
  physics.forward()
  observation = env.task.get_observation(physics)
  np.testing.assert_allclose(observation['torso_velocity'], torso_to_world.T @ world_velocity,
                             atol=1e-9)
  assert not np.allclose(observation['torso_velocity'], world_velocity, atol=0.1)

  body_rate = np.array([0.2, -0.4, 0.8])
  physics.data.qvel[:3] = 0.0
  physics.data.qvel[3:6] = body_rate  # A free joint's angular velocity: the body's own frame.
  physics.forward()
  observation = env.task.get_observation(physics)
  np.testing.assert_allclose(observation['torso_angular_velocity'], body_rate, atol=1e-9)
  assert not np.allclose(observation['torso_angular_velocity'], torso_to_world @ body_rate,
                         atol=0.1)


# ---------------------------------------------------------------------------------------------
# The initial state: upright at the origin, a random yaw, random joint angles within range.


def _start_positions(task_name, episodes=40):
  """qpos at the first observation of `episodes` episodes of one seeded environment."""
  env = _env(task_name)
  starts = [(env.reset(), env.physics.data.qpos.copy())[1] for _ in range(episodes)]
  return np.array(starts), env.physics.model


@pytest.mark.parametrize('task_name', ['walk_pos_x', 'goto'])
def test_episodes_start_upright_at_the_origin_facing_a_random_yaw(task_name):
  qpos, _ = _start_positions(task_name)
  np.testing.assert_array_equal(qpos[:, :2], 0.0)
  quat = qpos[:, 3:7]
  np.testing.assert_allclose(quat[:, 1:3], 0.0, atol=1e-12)  # A turn about z only: upright.
  yaws = 2 * np.arctan2(quat[:, 3], quat[:, 0])
  yaws = (yaws + np.pi) % (2 * np.pi) - np.pi
  # Uniform over the circle: all four quadrants, and the spread of a uniform draw (std 1.81; a
  # fixed yaw has 0).
  assert set(np.floor((yaws + np.pi) / (np.pi / 2)).astype(int)) == {0, 1, 2, 3}
  assert np.std(yaws) > 1.4


@pytest.mark.parametrize('task_name', ['walk_pos_x', 'goto'])
def test_episodes_start_with_each_joint_at_a_random_angle_within_its_range(task_name):
  qpos, model = _start_positions(task_name)
  hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mj.mjtJoint.mjJNT_HINGE]
  assert len(hinges) == _NUM_ACTIONS
  for joint in hinges:
    name = model.joint(joint).name
    lower, upper = model.jnt_range[joint]
    assert model.jnt_limited[joint] and lower < upper, name
    angles = qpos[:, model.jnt_qposadr[joint]]
    assert np.all((lower <= angles) & (angles <= upper)), (name, angles.min(), angles.max())
    assert np.ptp(angles) > 0.6 * (upper - lower), name  # Drawn across the range, not fixed.


# ---------------------------------------------------------------------------------------------
# Walk headings and goal-free walk models.


def _headings(seed, episodes=6):
  env = _env('walk', seed=seed)
  headings = []
  for _ in range(episodes):
    observation = env.reset().observation
    headings.append(env.task.heading)
    np.testing.assert_allclose(
        observation['command'], _rotate((math.cos(env.task.heading), math.sin(env.task.heading)),
                                        -_torso(env.physics)[1]), atol=1e-12)
  return headings


def test_walk_without_heading_draws_one_per_episode():
  headings = _headings(seed=1)
  assert len(set(headings)) == len(headings)
  assert all(-math.pi <= heading <= math.pi for heading in headings)
  assert _headings(seed=1) == headings
  assert _headings(seed=2) != headings


def test_walk_with_a_heading_keeps_it():
  env = _env('walk', heading=1.0)
  for _ in range(3):
    env.reset()
    assert env.task.heading == 1.0


@pytest.mark.parametrize('task_name', [name for name in _TASKS if name.startswith('walk')])
def test_walk_models_have_no_goal(task_name):
  physics = _env(task_name).physics
  assert mj.mj_name2id(physics.model.ptr, mj.mjtObj.mjOBJ_BODY, 'goal') == -1
  for name in _GOAL_GEOMS:
    assert mj.mj_name2id(physics.model.ptr, mj.mjtObj.mjOBJ_GEOM, name) == -1
  assert physics.model.nmocap == 0
  with pytest.raises(ValueError, match='no goal'):
    physics.goal_position()


# ---------------------------------------------------------------------------------------------
# Success.


@pytest.mark.parametrize('offset, radius, success', [
    ((0.0, 0.0), 0.5, True),
    ((0.3, -0.3), 0.5, True),    # 0.42 m
    ((0.49, 0.0), 0.5, True),
    ((0.0, 0.51), 0.5, False),
    ((0.4, 0.4), 0.5, False),    # 0.57 m
    ((3.0, 0.0), 0.5, False),
    ((0.0, 1.9), 2.0, True),
    ((0.0, 2.1), 2.0, False),
])
def test_goto_success_is_being_within_the_goal_radius(offset, radius, success):
  env = _env('goto', goal_radius=radius)
  env.reset()
  torso_xy = np.array([1.5, -0.5])
  _pose(env.physics, xy=torso_xy, quat=_quat(yaw=0.8))
  env.physics.set_goal_position(torso_xy + offset)
  assert env.physics.goal_distance() == pytest.approx(np.linalg.norm(offset))
  assert env.task.success(env.physics) == success


# ---------------------------------------------------------------------------------------------
# Bad input.


def _state(physics):
  data = physics.data
  return [data.time, data.qpos.copy(), data.qvel.copy(), data.ctrl.copy(), data.act.copy(),
          data.mocap_pos.copy()]


@pytest.mark.parametrize('action', [np.zeros(7), np.zeros(9), np.zeros((1, 8)), np.zeros((8, 1)),
                                    0.0, []], ids=['7', '9', '1x8', '8x1', 'scalar', 'empty'])
def test_action_of_the_wrong_shape_is_refused(action):
  env = _env('goto')
  env.reset()
  with pytest.raises(ValueError, match='shape'):
    env.step(action)


@pytest.mark.parametrize('bad', [np.nan, np.inf, -np.inf])
def test_non_finite_action_is_refused_and_changes_nothing(bad):
  env = _env('goto')
  env.reset()
  env.step(np.full(_NUM_ACTIONS, 0.5))
  before = _state(env.physics)
  action = np.zeros(_NUM_ACTIONS)
  action[3] = bad
  with pytest.raises(ValueError, match='NaN or inf'):
    env.step(action)
  for expected, actual in zip(before, _state(env.physics)):
    np.testing.assert_array_equal(expected, actual)
  assert env.step(np.zeros(_NUM_ACTIONS)).mid()  # The episode goes on.


def test_out_of_range_actions_are_clipped_in_ctrl():
  env = _env('goto')
  env.reset()
  action = np.array([5.0, -5.0, 1.5, -1.0001, 0.3, 1.0, -1.0, 100.0])
  env.step(action)
  np.testing.assert_array_equal(env.physics.data.ctrl, np.clip(action, -1.0, 1.0))


def test_out_of_range_actions_apply_no_more_than_full_force():
  env = _env('goto')
  env.reset()
  env.step(np.array([5.0, -5.0, 1.5, -1.0001, 0.3, 1.0, -1.0, 100.0]))
  five = env.physics.data.actuator_force.copy()
  env.reset()
  env.step(np.array([1.0, -1.0, 1.0, -1.0, 0.3, 1.0, -1.0, 1.0]))
  np.testing.assert_allclose(five, env.physics.data.actuator_force, rtol=1e-12)


@pytest.mark.parametrize('task_name, kwargs', [
    ('goto', {'goal_distance': (-1.0, 2.0)}),
    ('goto', {'goal_distance': (3.0, 2.0)}),
    ('goto', {'goal_distance': (1.0, np.inf)}),
    ('goto', {'goal_distance': (np.nan, 2.0)}),
    ('goto', {'goal': (np.nan, 0.0)}),
    ('goto', {'goal': (1.0, np.inf)}),
    ('goto', {'goal': (1.0, 2.0, 0.0)}),
    ('goto', {'goal': 3.0}),
    ('goto', {'goal_radius': 0.0}),
    ('goto', {'goal_radius': -0.5}),
    ('goto', {'goal_radius': np.nan}),
    ('walk', {'heading': np.nan}),
    ('walk', {'heading': np.inf}),
    ('walk', {'target_speed': 0.0}),
    ('walk', {'target_speed': -1.0}),
    ('walk', {'target_speed': np.inf}),
    ('walk_pos_x', {'target_speed': 0.0}),
])
def test_invalid_task_arguments_are_refused(task_name, kwargs):
  with pytest.raises(ValueError):
    _env(task_name, **kwargs)


def test_a_huge_but_finite_goal_is_refused_or_rewarded_finitely():
  # The task accepts any finite goal; then its reward must stay a number in [0, 1].
  try:
    env = _env('goto', goal=(1e200, 0.0))
  except ValueError:
    return
  env.reset()
  reward = env.step(np.zeros(_NUM_ACTIONS)).reward
  assert 0.0 <= reward <= 1.0


# ---------------------------------------------------------------------------------------------
# Task arguments and actions of the wrong kind (issue 9, item 11).

@pytest.mark.parametrize('task, kwargs, name', [
    ('walk_pos_x', {'time_limit': float('nan')}, 'time_limit'),
    ('goto', {'time_limit': 0}, 'time_limit'),
    ('walk', {'time_limit': -5.0}, 'time_limit'),
    ('goto', {'time_limit': 'ten'}, 'time_limit'),
    ('walk', {'target_speed': 'fast'}, 'target_speed'),
    ('walk', {'heading': '1.5'}, 'heading'),
    ('walk', {'heading': 1j}, 'heading'),
    ('goto', {'goal_radius': 'half'}, 'goal_radius'),
    ('goto', {'goal': ('one', 'two')}, 'goal'),
    ('goto', {'goal_distance': 'far'}, 'goal_distance'),
])
def test_bad_task_arguments_are_refused_naming_them(task, kwargs, name):
  with pytest.raises(ValueError, match=name):
    locogen_suite.load('locogen_ant', task, task_kwargs=kwargs)


def test_an_infinite_time_limit_means_no_limit():
  env = locogen_suite.load('locogen_ant', 'walk_pos_x',
                           task_kwargs={'time_limit': float('inf'), 'random': 0})
  env.reset()
  for _ in range(250):  # Past the default 10 s (200 steps).
    assert not env.step(np.zeros(8)).last() or math.isfinite(env.physics.data.time)


def test_complex_actions_are_refused_and_change_nothing():
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  env.reset()
  qpos = env.physics.data.qpos.copy()
  with pytest.raises(ValueError, match='real'):
    env.step(np.full(8, 0.5 + 0.5j))
  np.testing.assert_array_equal(env.physics.data.qpos, qpos)
  factory = functools.partial(locogen_suite.load, 'locogen_ant', 'goto')
  with vector_env.batched(lambda i: factory(), 2) as batch:
    batch.reset()
    with pytest.raises(ValueError, match='real'):
      batch.step(np.full((2, 8), 0.5j))


# ---------------------------------------------------------------------------------------------
# Divergence.


def _blow_up_velocity(physics):
  # A rotational speed: the quaternion stays normalised, so MuJoCo flags the velocity, not qpos.
  physics.data.qvel[3] = 1e12


def _blow_up_position(physics):
  physics.data.qpos[0] = 1e12


def _blow_up_acceleration(physics):
  physics.model.actuator_gear[:, 0] = 1e30


@pytest.mark.parametrize('blow_up, warning', [
    (_blow_up_velocity, 'mjWARN_BADQVEL'),
    (_blow_up_position, 'mjWARN_BADQPOS'),
    (_blow_up_acceleration, 'mjWARN_BADQACC'),
], ids=['qvel', 'qpos', 'qacc'])
def test_divergence_ends_the_episode_cleanly_and_the_next_one_is_normal(blow_up, warning):
  env = _env('goto')
  gear = env.physics.model.actuator_gear.copy()
  env.reset()
  env.step(np.zeros(_NUM_ACTIONS))
  assert _warning_counts(env.physics) == dict.fromkeys(_warning_counts(env.physics), 0)
  blow_up(env.physics)
  time_step = env.step(np.ones(_NUM_ACTIONS))  # MuJoCo must not raise, nor dm_control.

  assert _warning_counts(env.physics)[warning] >= 1
  assert env.physics.diverged()
  assert time_step.last()
  assert time_step.discount == 0.0
  assert np.isfinite(time_step.reward)
  for key, value in time_step.observation.items():
    assert np.all(np.isfinite(value)), key

  env.physics.model.actuator_gear[:] = gear
  time_step = env.reset()
  assert time_step.first()
  assert not env.physics.diverged()
  assert _warning_counts(env.physics) == dict.fromkeys(_warning_counts(env.physics), 0)
  rng = np.random.RandomState(0)
  for _ in range(20):
    time_step = env.step(rng.uniform(-1, 1, _NUM_ACTIONS))
    assert time_step.mid() and time_step.discount == 1.0
    assert not env.physics.diverged()
    assert all(np.all(np.isfinite(value)) for value in time_step.observation.values())


def test_after_a_divergence_the_environment_resets_by_itself():
  env = _env('walk_pos_x')
  env.reset()
  _blow_up_velocity(env.physics)
  assert env.step(np.zeros(_NUM_ACTIONS)).last()
  assert env.step(np.zeros(_NUM_ACTIONS)).first()
  assert not env.physics.diverged()
  assert env.step(np.zeros(_NUM_ACTIONS)).mid()


# ---------------------------------------------------------------------------------------------
# Rendering through EGL.


def _target_pixels(image):
  """Pixels of the 'target' material (0.6, 0.3, 0.3): red well above green, green close to blue."""
  red, green, blue = (image[..., i].astype(int) for i in range(3))
  return (red - np.maximum(green, blue) > 40) & (abs(green - blue) < 20)


@pytest.mark.parametrize('camera_id', [0, 'tracking', 'top'])
def test_rendering_gives_non_blank_images(egl, camera_id):
  del egl
  env = _env('goto')
  env.reset()
  image = env.physics.render(64, 64, camera_id=camera_id)
  assert image.shape == (64, 64, 3) and image.dtype == np.uint8
  assert image.std() > 10
  assert len(np.unique(image.reshape(-1, 3), axis=0)) > 20


def test_top_view_shows_the_goal_where_it_is(egl):
  del egl
  env = _env('goto', goal=(4.0, 3.0))
  env.reset()
  size = 128
  image = env.physics.render(size, size, camera_id='top')
  target = _target_pixels(image)
  assert target.sum() >= 10
  # The top camera looks straight down from 24 m (fovy 45): world +x is right, +y is up.
  metres_to_pixels = (size / 2) / (24 * math.tan(math.radians(45 / 2)))
  row, column = np.argwhere(target).mean(axis=0)
  assert column == pytest.approx(size / 2 + 4.0 * metres_to_pixels, abs=4)
  assert row == pytest.approx(size / 2 - 3.0 * metres_to_pixels, abs=4)
  # The segmentation agrees: those pixels are the goal's geoms.
  segmentation = env.physics.render(size, size, camera_id='top', segmentation=True)
  goal = np.isin(segmentation[..., 0], _goal_geom_ids(env.physics)) & (
      segmentation[..., 1] == mj.mjtObj.mjOBJ_GEOM)
  assert (target & goal).sum() >= 0.8 * target.sum()
  # Moved out of view, the goal's colour is gone.
  env.physics.set_goal_position((40.0, 40.0))
  env.physics.forward()
  assert _target_pixels(env.physics.render(size, size, camera_id='top')).sum() <= 2


def test_camera_0_follows_the_ant():
  # The model says camera 0, the default of dm_control's pixel wrappers, follows the ant.
  model = _env('goto').physics.model
  assert model.id2name(0, 'camera') == 'tracking'
  assert model.cam_mode[0] == mj.mjtCamLight.mjCAMLIGHT_TRACKCOM
