"""agents/envs/rollout_env.py: RolloutEnvironment, one MuJoCo batch, steps the suite environments'
time steps."""

import functools
import os

import dm_env
from dm_control import suite as dm_suite
import numpy as np
import pytest

from agents.envs import environments
from agents.envs import rollout_env
from agents.envs import vector_env
import locogen_suite
from tests import helpers

needs_batch = pytest.mark.skipif(rollout_env.mujoco_batch is None,
                                 reason='this MuJoCo has no mujoco.batch (3.17 or later)')
_POOL = os.path.join(helpers.PRETRAINED, 'start_states.npz')


def _factory(task, **kwargs):
  return functools.partial(environments.make_environment, 'locogen_ant', task, kwargs, 3)


# Short time limits, so that both falls and time limits end episodes; the pool, fall costs and
# frequent joystick command changes, so that each draw the tasks make is exercised.
_TASKS = [
    ('walk_pos_x', dict(time_limit=1.5)),
    ('walk', dict(time_limit=2.0, start_states=_POOL, fall_cost=1.0)),
    ('goto', dict(time_limit=1.5, goal_distance=(0.5, 2.0))),
    ('joystick', dict(time_limit=2.0, change_interval=0.3, stand_probability=0.3,
                      fall_cost=0.5)),
]


@needs_batch
@pytest.mark.parametrize('task,kwargs', _TASKS)
def test_time_steps_equal_the_suite_environments(task, kwargs):
  num_envs, steps = 6, 160
  make = _factory(task, **kwargs)
  rng = np.random.default_rng(0)
  # Half the environments thrash (and fall), half barely move (and reach the time limit).
  scale = np.where(np.arange(num_envs) < num_envs // 2, 1.5, 0.15)[:, None]
  info = environments.command_velocity
  with rollout_env.RolloutEnvironment(make, num_envs, num_threads=2, info=info) as batch, \
       vector_env.batched(make, num_envs, 0, info=info) as suite:
    assert batch.observation_spec() == suite.observation_spec()
    assert batch.action_spec() == suite.action_spec()
    pairs = [(batch.reset(), suite.reset())]
    infos = [(dict(batch.info), dict(suite.info))]
    for _ in range(steps):
      action = rng.normal(size=(num_envs, 8)) * scale
      pairs.append((batch.step(action), suite.step(action)))
      infos.append((dict(batch.info), dict(suite.info)))
    for (ours, theirs), (our_info, their_info) in zip(pairs, infos):
      np.testing.assert_array_equal(ours.step_type, theirs.step_type)
      np.testing.assert_array_equal(ours.discount, theirs.discount)
      np.testing.assert_allclose(ours.reward, theirs.reward, rtol=0, atol=1e-6)
      assert ours.observation.keys() == theirs.observation.keys()
      for key, value in theirs.observation.items():
        assert ours.observation[key].dtype == value.dtype
        np.testing.assert_allclose(ours.observation[key], value, rtol=0, atol=1e-9, err_msg=key)
      assert our_info.keys() == their_info.keys() == {'speed', 'drift'}
      for key, value in their_info.items():
        np.testing.assert_allclose(our_info[key], value, rtol=0, atol=1e-9, err_msg=key)
    # The same random streams: every episode drew what the suite's drew.
    for ours, theirs in zip(batch.random_states(), suite.random_states()):
      assert ours[2] == theirs[2] and np.array_equal(ours[1], theirs[1])
  last = np.array([theirs.step_type == dm_env.StepType.LAST for _, theirs in pairs])
  discount = np.array([theirs.discount for _, theirs in pairs])
  assert (last & (discount == 0)).sum() >= 3  # Falls,
  assert (last & (discount == 1)).sum() >= 3  # and time limits.


@needs_batch
def test_start_states_and_commands_are_the_episodes():
  make = _factory('walk', start_states=_POOL, start_probability=0.5)
  with rollout_env.RolloutEnvironment(make, 8) as batch, \
       vector_env.batched(make, 8) as suite:
    batch.reset(), suite.reset()
    started = batch.call(lambda env: env.task.start_index)
    assert started == suite.call(lambda env: env.task.start_index)
    assert any(s is None for s in started) and any(s is not None for s in started)
    headings = batch.call(lambda env: env.task.heading)
    assert headings == suite.call(lambda env: env.task.heading)
    assert len(set(headings)) == 8


@needs_batch
@pytest.mark.parametrize('action,message', [
    (np.zeros((4, 7)), 'shape'), (np.full((4, 8), np.nan), 'NaN or inf'),
    (np.zeros((4, 8), complex), 'real numbers'), (np.full((4, 8), 'a'), 'real numbers')])
def test_bad_actions_raise_as_batched_environments_do(action, message):
  make = _factory('walk_pos_x')
  with rollout_env.RolloutEnvironment(make, 4) as batch, \
       vector_env.batched(make, 4) as suite:
    batch.reset(), suite.reset()
    errors = []
    for env in (batch, suite):
      with pytest.raises(ValueError, match=message) as raised:
        env.step(action)
      errors.append(str(raised.value))
    assert errors[0] == errors[1]
    # Nothing moved: the next step is the suite's.
    action = np.full((4, 8), 0.3)
    np.testing.assert_allclose(batch.step(action).observation['joint_angles'],
                               suite.step(action).observation['joint_angles'], atol=1e-12)


@needs_batch
def test_call_sees_the_batch_state_and_keeps_what_it_changes():
  make = _factory('goto')
  with rollout_env.RolloutEnvironment(make, 3) as batch, \
       vector_env.batched(make, 3) as suite:
    batch.reset(), suite.reset()
    for _ in range(5):
      timestep = batch.step(np.full((3, 8), 0.2))
      suite.step(np.full((3, 8), 0.2))
    heights = batch.call(lambda env: float(env.physics.torso_height()[0]))
    np.testing.assert_allclose(heights, timestep.observation['torso_height'][:, 0], atol=1e-12)
    goals = [(1.0, 2.0), (-3.0, 0.5), (0.0, -1.0)]
    for env in (batch, suite):
      env.call(lambda env, goal: env.physics.set_goal_position(goal), goals)
    ours, theirs = batch.step(np.zeros((3, 8))), suite.step(np.zeros((3, 8)))
    np.testing.assert_allclose(ours.observation['command'], theirs.observation['command'],
                               atol=1e-9)
    np.testing.assert_allclose(ours.reward, theirs.reward, atol=1e-6)


@needs_batch
def test_random_states_round_trip():
  make = _factory('joystick')
  with rollout_env.RolloutEnvironment(make, 3) as batch:
    batch.reset()
    saved = batch.random_states()
    first = batch.call(lambda env: env.task.random.uniform())
    batch.set_random_states(saved)
    assert batch.call(lambda env: env.task.random.uniform()) == first


def _mixed(index):
  return locogen_suite.load('locogen_ant', 'walk', task_kwargs={
      'random': index, 'target_speed': 3.0 if index < 2 else 2.0})


@needs_batch
def test_environments_must_share_their_task():
  with pytest.raises(ValueError, match='environment 2: its task or model differs'):
    rollout_env.RolloutEnvironment(_mixed, 3)


def _flat(index):
  return locogen_suite.load('locogen_ant', 'walk', task_kwargs={'random': index},
                            environment_kwargs={'flat_observation': True})


def _other_info(env):
  return {'height': float(env.physics.torso_height()[0])}


@needs_batch
@pytest.mark.parametrize('make,info,reason', [
    (_flat, None, 'observations'),
    (lambda index: dm_suite.load('cartpole', 'balance'), None, 'batched rollout_'),
    (_factory('walk'), _other_info, "'_other_info' has no batched version"),
    (_factory('walk_rough'), None, 'each environment\'s own model'),
    (_factory('goto_obstacles'), None, 'each environment\'s own model')])
def test_what_it_cannot_step_is_said(make, info, reason):
  assert reason in rollout_env.unsupported(make(0), info)
  with pytest.raises(ValueError, match=reason):
    rollout_env.RolloutEnvironment(make, 2, info=info)


@needs_batch
def test_pushes_and_curriculum_stages_step_as_the_suite_does():
  # A kick every 4 steps on average, on a curriculum moved on mid-run as training moves it.
  make = functools.partial(environments.make_environment, 'locogen_ant', 'joystick',
                           {'curriculum': ((0, {}), (10, {'push_speed': 1.0,
                                                          'push_interval': 0.2}))}, 0)
  assert rollout_env.unsupported(make(0)) is None
  batch = rollout_env.RolloutEnvironment(make, 3)
  suite_envs = [make(i) for i in range(3)]
  batch.reset()
  last = [env.reset() for env in suite_envs]
  actions = np.random.RandomState(2).uniform(-1, 1, (120, 3, 8))
  kicked = 0
  for t in range(120):
    if t == 40:
      batch.call(lambda env: env.task.set_stage(1))
      for env in suite_envs:
        env.task.set_stage(1)
    before = [env.physics.data.qvel[:2].copy() for env in suite_envs]
    step = batch.step(actions[t])
    last = [env.reset() if previous.last() else env.step(actions[t, i])
            for i, (env, previous) in enumerate(zip(suite_envs, last))]
    for i, time_step in enumerate(last):
      kicked += t > 40 and np.linalg.norm(suite_envs[i].physics.data.qvel[:2] - before[i]) > 0.8
      for key, value in time_step.observation.items():
        np.testing.assert_allclose(step.observation[key][i], value, rtol=0, atol=1e-9)
      np.testing.assert_allclose(step.reward[i], time_step.reward or 0.0, rtol=0, atol=1e-9)
  assert kicked > 20  # About 3 * 80 / 4 kicks came, and each stepped as the suite's.


def test_the_batch_turns_and_scores_as_the_suite_does():
  make = functools.partial(environments.make_environment, 'locogen_ant', 'walk',
                           {'change_interval': 0.3}, 0)
  assert rollout_env.unsupported(make(0), environments.command_velocity) is None
  batch = rollout_env.RolloutEnvironment(make, 3, info=environments.command_velocity)
  suite_envs = [make(i) for i in range(3)]
  batch.reset()
  last = [env.reset() for env in suite_envs]
  actions = np.random.RandomState(1).uniform(-1, 1, (250, 3, 8))
  headings = set()
  for t in range(250):
    step = batch.step(actions[t])
    last = [env.reset() if previous.last() else env.step(actions[t, i])
            for i, (env, previous) in enumerate(zip(suite_envs, last))]
    for i, time_step in enumerate(last):
      np.testing.assert_allclose(step.reward[i], time_step.reward or 0.0, rtol=0, atol=1e-9)
      np.testing.assert_allclose(step.observation['command'][i],
                                 time_step.observation['command'], rtol=0, atol=1e-9)
      headings.add(suite_envs[i].task.heading)
  assert len(headings) > 3 * 3  # Every episode's drawn heading, and turns from it.
