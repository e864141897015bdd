"""locogen_suite/locogen_ant.py: each task's reward, command and command velocity are one
function, which gives one state (get_reward, get_observation, command_velocity) what it gives a
batch of states (rollout_reward, rollout_observation, rollout_command_velocity, rollout_fallen:
what the planner and RolloutEnvironment step with)."""

import math

import mujoco
import numpy as np
import pytest

import locogen_suite
from locogen_suite import locogen_ant


def _random_states(env, rng, count):
  """Sets `count` random states (and goals, for goto) on env.physics; yields after each."""
  physics = env.physics
  model, data = physics.model.ptr, physics.data.ptr
  for _ in range(count):
    data.qpos[:3] = rng.uniform(-5, 5, 3)
    data.qpos[3:] = rng.normal(size=model.nq - 3)  # Unnormalised quaternions too.
    data.qvel[:] = rng.normal(scale=2.0, size=model.nv)
    if env.task.COMMAND == 'goal':
      physics.set_goal_position(rng.uniform(-6, 6, 2))
    mujoco.mj_forward(model, data)
    yield physics


@pytest.mark.parametrize('task,kwargs', [
    ('walk', {'heading': 0.0}), ('walk', {'heading': math.pi / 2}),
    ('walk', {'heading': 2.3, 'target_speed': 2.0}), ('walk_neg_x', {}), ('goto', {}),
    ('goto', {'goal_radius': 1.5})])
def test_rollout_reward_equals_get_reward(task, kwargs):
  env = locogen_suite.load('locogen_ant', task, task_kwargs=dict(kwargs, random=0))
  env.reset()
  rng = np.random.default_rng(1)
  qpos, qvel, sensordata, goals, expected, fallen = [], [], [], [], [], []
  for physics in _random_states(env, rng, 300):
    qpos.append(physics.data.qpos.copy())
    qvel.append(physics.data.qvel.copy())
    sensordata.append(physics.data.sensordata.copy())
    goals.append(physics.goal_position() if env.task.COMMAND == 'goal' else None)
    expected.append(env.task.get_reward(physics))
    fallen.append(physics.has_fallen())
  goal = np.array(goals) if env.task.COMMAND == 'goal' else None
  # Batched over two leading dimensions, as a planner's [samples, steps] are.
  actual = env.task.rollout_reward(np.reshape(qpos, (30, 10, -1)), np.reshape(qvel, (30, 10, -1)),
                                   np.reshape(sensordata, (30, 10, -1)),
                                   None if goal is None else goal.reshape(30, 10, 2))
  np.testing.assert_allclose(actual.ravel(), expected, rtol=0, atol=1e-6)
  assert 0 < np.ptp(expected)  # The states span a range of rewards.
  np.testing.assert_array_equal(locogen_ant.rollout_fallen(np.array(qpos)), fallen)
  assert 0 < np.mean(fallen) < 1


@pytest.mark.parametrize('task,kwargs', [
    ('walk', {'heading': 0.7}), ('walk_neg_y', {}), ('goto', {})])
def test_rollout_observation_equals_get_observation(task, kwargs):
  env = locogen_suite.load('locogen_ant', task, task_kwargs=dict(kwargs, random=0))
  env.reset()
  rng = np.random.default_rng(2)
  qpos, qvel, goals, expected = [], [], [], []
  for physics in _random_states(env, rng, 60):
    qpos.append(physics.data.qpos.copy())
    qvel.append(physics.data.qvel.copy())
    goals.append(physics.goal_position() if env.task.COMMAND == 'goal' else None)
    expected.append(env.task.get_observation(physics))
  goal = np.reshape(goals, (6, 10, 2)) if env.task.COMMAND == 'goal' else None
  actual = env.task.rollout_observation(np.reshape(qpos, (6, 10, -1)),
                                        np.reshape(qvel, (6, 10, -1)), goal)
  assert list(actual) == list(expected[0])
  for key in actual:
    np.testing.assert_allclose(actual[key].reshape(60, -1), [e[key] for e in expected],
                               rtol=0, atol=1e-9, err_msg=key)


@pytest.mark.parametrize('task', ['walk', 'joystick', 'goto'])
def test_a_batch_scores_each_state_with_its_own_command(task):
  envs = [locogen_suite.load('locogen_ant', task, task_kwargs={'random': i, 'fall_cost': 1.0}
                             if task != 'goto' else {'random': i}) for i in range(10)]
  rng = np.random.default_rng(0)
  states, expected = [], []
  for env in envs:
    env.reset()
    for _ in range(rng.integers(1, 40)):
      if env.step(rng.uniform(-1, 1, 8)).last():
        break
    physics = env.physics
    goal = physics.goal_position() if task == 'goto' else np.zeros(2)
    command = env.task.world_command()
    states.append((physics.data.qpos.copy(), physics.data.qvel.copy(), goal,
                   np.zeros(2) if command is None else command))
    expected.append((env.task.get_reward(physics), env.task.get_observation(physics),
                     env.task.command_velocity(physics)))
  qpos, qvel, goal, command = (np.array(x) for x in zip(*states))
  task = envs[0].task
  np.testing.assert_allclose(task.rollout_reward(qpos, qvel, None, goal, command),
                             [e[0] for e in expected], rtol=0, atol=1e-9)
  observation = task.rollout_observation(qpos, qvel, goal, command)
  for key in observation:
    np.testing.assert_allclose(observation[key], [e[1][key] for e in expected], atol=1e-9)
  np.testing.assert_allclose(np.stack(task.rollout_command_velocity(qpos, qvel, goal, command), -1),
                             [e[2] for e in expected], rtol=0, atol=1e-9)
  if isinstance(task, locogen_ant.Joystick):  # Standing and moving commands alike.
    speeds = np.hypot(*command.T)
    assert (speeds == 0).any() or len(set(speeds)) > 1


@pytest.mark.parametrize('task', ['walk', 'joystick', 'goto'])
def test_a_reward_is_one_function_of_floats_and_of_arrays(task):
  env = locogen_suite.load('locogen_ant', task, task_kwargs={'random': 3, 'fall_cost': 2.0}
                           if task != 'goto' else {'random': 3})
  env.reset()
  rng = np.random.default_rng(3)
  states, expected = [], []
  for physics in _random_states(env, rng, 50):
    vx, vy = physics.horizontal_velocity()
    inputs = env.task._inputs(physics)  # pylint: disable=protected-access
    states.append((vx, vy, float(physics.torso_upright()), *inputs))
    expected.append((env.task.reward(*states[-1]), env.task.along_command(vx, vy, *inputs)))
    assert isinstance(expected[-1][0], float)
  columns = [np.array(column) for column in zip(*states)]
  # Bit for bit but for numpy's exp and hypot, which may differ from math's in the last place.
  np.testing.assert_allclose(env.task.reward(*columns), [e[0] for e in expected], rtol=1e-14,
                             atol=1e-15)
  np.testing.assert_allclose(np.stack(env.task.along_command(*columns[:2], *columns[3:]), -1),
                             [e[1] for e in expected], rtol=1e-14, atol=1e-15)
