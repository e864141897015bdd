"""locogen_suite: every task (locogen_ant), tolerance (rewards) and Gymnasium environment
(gym_envs) pickles, and an unpickled one steps identically."""

import copy
import pickle

import mujoco
import numpy as np
import pytest

import locogen_suite
from locogen_suite import rewards

# mjData's whole integration state: time, qpos, qvel, act, warm start, ctrl, mocap poses, forces.
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _full_state(physics):
  state = np.empty(mujoco.mj_stateSize(physics.model.ptr, _STATE))
  mujoco.mj_getState(physics.model.ptr, physics.data.ptr, state, _STATE)
  return state


def _set_full_state(physics, state):
  mujoco.mj_setState(physics.model.ptr, physics.data.ptr, state, _STATE)
  mujoco.mj_forward(physics.model.ptr, physics.data.ptr)


def _assert_same_time_steps(first, second):
  assert first.step_type == second.step_type
  assert first.reward == second.reward and first.discount == second.discount
  assert first.observation.keys() == second.observation.keys()
  for key in first.observation:
    np.testing.assert_array_equal(first.observation[key], second.observation[key], err_msg=key)


def _step_both(envs, actions):
  for action in actions:
    first, second = (env.step(action) for env in envs)
    _assert_same_time_steps(first, second)


@pytest.mark.parametrize('domain_name,task_name', locogen_suite.ALL_TASKS)
def test_task_pickles_and_the_copy_steps_identically(domain_name, task_name):
  env = locogen_suite.load(domain_name, task_name, task_kwargs={'random': 0})
  actions = np.random.RandomState(1).uniform(-1, 1, size=(40, 8))
  env.reset()
  for action in actions[:10]:
    env.step(action)
  copied = pickle.loads(pickle.dumps(env))
  assert type(copied.physics) is type(env.physics)
  _step_both((env, copied), actions[10:])


@pytest.mark.parametrize('domain_name,task_name', locogen_suite.ALL_TASKS)
def test_unpickled_env_set_to_the_originals_state_steps_identically(domain_name, task_name):
  env = locogen_suite.load(domain_name, task_name, task_kwargs={'random': 0})
  fresh = pickle.loads(pickle.dumps(env))  # Pickled before any episode.
  actions = np.random.RandomState(1).uniform(-1, 1, size=(30, 8))
  env.reset()
  fresh.reset()
  for action in actions[:10]:
    env.step(action)
  # The original's state: the simulation (goal included: it is a mocap pose), the task's random
  # state and its episode's draws, and the environment's step count.
  _set_full_state(fresh.physics, _full_state(env.physics))
  fresh.task.random.set_state(env.task.random.get_state())
  fresh.task.__dict__.update(copy.deepcopy(
      {key: value for key, value in vars(env.task).items() if key != '_random'}))
  fresh._step_count = env._step_count  # pylint: disable=protected-access
  _step_both((env, fresh), actions[10:])
  # And through the end of the episode into the next one, which the random state draws.
  for _ in range(400):
    first, second = env.step(np.zeros(8)), fresh.step(np.zeros(8))
    _assert_same_time_steps(first, second)
    if first.first():
      break


@pytest.mark.parametrize('kwargs', [
    {}, {'bounds': (0, 1), 'margin': 2.0, 'sigmoid': 'linear', 'value_at_margin': 0},
    {'bounds': (1, 1), 'margin': 0.5, 'sigmoid': 'gaussian'}, {'bounds': (-1, 2)},
    {'bounds': (0, 1), 'margin': 1.0, 'sigmoid': 'tanh_squared'}])
def test_tolerances_pickle_and_keep_their_values(kwargs):
  tolerance = rewards.make_tolerance(**kwargs)
  copied = pickle.loads(pickle.dumps(tolerance))
  x = np.linspace(-4, 5, 101)
  assert [copied(v) for v in x] == [tolerance(v) for v in x]
  np.testing.assert_array_equal(copied(x), tolerance(x))
  assert repr(copied) == repr(tolerance)


def test_gymnasium_envs_pickle_and_the_copies_step_identically():
  gym = pytest.importorskip('gymnasium')
  pytest.importorskip('shimmy')
  from locogen_suite import gym_envs  # pylint: disable=g-import-not-at-top
  for id_ in gym_envs.ENV_IDS:
    env = gym.make(id_)
    env.reset(seed=0)
    actions = np.random.RandomState(1).uniform(-1, 1, size=(20, 8)).astype(np.float32)
    for action in actions[:5]:
      env.step(action)
    copied = pickle.loads(pickle.dumps(env))
    assert copied.metadata['render_fps'] == env.metadata['render_fps'] == 20, id_
    assert copied.action_space == env.action_space and copied.action_space.dtype == np.float32
    for action in actions[5:]:
      first, second = env.step(action), copied.step(action)
      for key in first[0]:
        np.testing.assert_array_equal(first[0][key], second[0][key], err_msg=f'{id_} {key}')
      assert first[1:4] == second[1:4], id_
