"""agents/methods/takeover.py: walk's heading turns, FixedHeading primitives, one network for four."""

import functools
import math
import os

import mujoco
import numpy as np
import pytest
import torch

from agents.envs import environments
from agents import experiments
from agents import networks
from agents.envs import observations
from agents import policies
from agents.policies import primitives
from agents.envs import rollout_env
from agents.methods import takeover
import locogen_suite
from locogen_suite import locogen_ant

_QUARTER = (np.pi / 2, np.pi, -np.pi / 2)


def _headings(env, steps, actions=None):
  env.reset()
  headings = [env.task.heading]
  for t in range(steps):
    env.step(np.zeros(8) if actions is None else actions[t])
    headings.append(env.task.heading)
  return np.array(headings)


def test_the_heading_turns_by_quarters_and_halves_at_the_mean_interval():
  env = locogen_suite.load('locogen_ant', 'walk',
                           task_kwargs={'change_interval': 0.5, 'time_limit': 1000, 'random': 3})
  headings = _headings(env, 4000)
  turns = np.diff(headings)
  turns = turns[turns != 0]
  turns = np.remainder(turns + np.pi, 2 * np.pi) - np.pi  # In [-pi, pi).
  assert np.isclose(np.abs(turns)[:, None], np.abs(_QUARTER), rtol=0, atol=1e-9).any(1).all()
  # 4000 steps of 0.05 s at one turn a 0.5 s on average: about 400 turns, a third of each kind.
  assert 330 < len(turns) < 470
  for size in (np.pi / 2, np.pi):
    share = np.mean(np.isclose(np.abs(turns), size))
    assert (0.2 < share < 0.47) if size == np.pi else (0.53 < share < 0.8)
  assert env.task.changes_command


def test_without_turns_the_seeded_episodes_are_unchanged():
  plain = locogen_suite.load('locogen_ant', 'walk', task_kwargs={'random': 5})
  inf = locogen_suite.load('locogen_ant', 'walk',
                           task_kwargs={'random': 5, 'change_interval': float('inf')})
  actions = np.random.RandomState(0).uniform(-1, 1, (300, 8))
  np.testing.assert_array_equal(_headings(plain, 300, actions), _headings(inf, 300, actions))
  np.testing.assert_array_equal(plain.physics.data.qpos, inf.physics.data.qpos)
  assert not plain.task.changes_command


@pytest.mark.parametrize('interval', [0, -1.0, float('nan'), 'often', [1.0]])
def test_change_interval_must_be_a_positive_number(interval):
  with pytest.raises(ValueError, match='change_interval must be a positive number'):
    locogen_suite.load('locogen_ant', 'walk', task_kwargs={'change_interval': interval})


def test_a_fixed_heading_task_refuses_turns():
  with pytest.raises(ValueError, match='change_interval is for the walk task'):
    locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'change_interval': 3.0})


def test_the_batched_twin_turns_and_scores_as_the_suite_does():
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


def _policy(seed=0):
  torch.manual_seed(seed)
  spec = locogen_suite.load('locogen_ant', 'walk').observation_spec()
  network = networks.NetworkConfig(obs_keys=takeover.KEYS,
                                   obs_dim=observations.size(spec, takeover.KEYS), action_dim=8,
                                   hidden=(16, 16), activation='tanh')
  policy = networks.GaussianPolicy(network)
  with torch.no_grad():  # A normaliser that is not the identity, as a trained one.
    policy.normalizer.mean.normal_()
    policy.normalizer.var.uniform_(0.5, 2.0)
  return policy


@pytest.fixture(scope='module')
def primitive_files(tmp_path_factory):
  folder = tmp_path_factory.mktemp('primitives')
  policy = _policy()
  paths = {}
  for task, heading in locogen_suite.HEADINGS.items():
    paths[task] = str(folder / f'{task}.pt')
    policies.save_fixed_heading(paths[task], policy, heading, {'task': task})
  return paths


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
  along_y = locogen_ant.to_yaw_frame(goto.observation['torso_orientation'], (0.0, 1.0))
  np.testing.assert_allclose(pos_y.observation(goto.observation)['command'], along_y)


def test_stacked_primitives_match_the_files(primitive_files):
  loaded = {task: policies.load_policy(path) for task, path in primitive_files.items()}
  stacked = primitives.StackedPrimitives.from_policies(loaded)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 1})
  time_step = env.reset()
  batch = []
  for _ in range(5):
    batch.append(time_step.observation)
    time_step = env.step(np.random.RandomState(0).uniform(-1, 1, 8))
  single = stacked.actions(time_step.observation)
  for k, task in enumerate(loaded):
    np.testing.assert_allclose(single[k], loaded[task].actions(time_step.observation), atol=1e-6)
  observation = {key: np.stack([o[key] for o in batch]) for key in batch[0]}
  actions = stacked.actions(observation)
  for k, task in enumerate(loaded):
    np.testing.assert_allclose(actions[k], loaded[task].actions(observation), atol=1e-6)


def test_a_fixed_heading_file_must_say_its_heading_and_read_a_command(tmp_path):
  policy = _policy()
  path = str(tmp_path / 'p.pt')
  policies.save(path, policies.GAUSSIAN, network_config=policy.config.to_dict(),
                state_dict=policy.state_dict(), metadata={'command': 'fixed_heading'})
  with pytest.raises(policies.checkpointing.CheckpointError, match='lacks metadata.heading'):
    policies.load_policy(path)
  policies.save(path, policies.GAUSSIAN, network_config=policy.config.to_dict(),
                state_dict=policy.state_dict(),
                metadata={'command': 'fixed_heading', 'heading': float('nan')})
  with pytest.raises(policies.checkpointing.CheckpointError, match='invalid metadata.heading'):
    policies.load_policy(path)


def test_a_run_writes_the_walker_and_four_primitive_files_of_one_network(tmp_path):
  config = experiments.TrainConfig(task='walk', agent='takeover', num_steps=2 * 8 * 16,
                                  num_envs=8, num_workers=1, workdir=str(tmp_path / 'run'),
                                  eval_episodes=0, hidden=(16, 16))
  path = experiments.train(config, progress=False)
  walker = torch.load(path, weights_only=True)
  assert walker['metadata']['command'] == 'direction'  # On goto through StopAtGoal.
  assert tuple(walker['network_config']['obs_keys']) == takeover.KEYS
  for task, heading in locogen_suite.HEADINGS.items():
    state = torch.load(tmp_path / 'run' / f'{task}.pt', weights_only=True)
    assert state['metadata']['heading'] == heading and state['metadata']['task'] == task
    for key, value in walker['state_dict'].items():
      torch.testing.assert_close(state['state_dict'][key], value, rtol=0, atol=0)
  task_kwargs = torch.load(path, weights_only=True)['metadata']['task_kwargs']
  assert '"change_interval": 3.0' in task_kwargs


def test_takeover_runs_on_walk_only(tmp_path):
  config = experiments.TrainConfig(task='walk_pos_x', agent='takeover', workdir=str(tmp_path))
  with pytest.raises(ValueError, match="runs on the tasks \\['walk'\\]"):
    experiments.train(config, progress=False)


def test_the_preset_sizes_apply_where_the_config_leaves_the_defaults():
  resolved = experiments.resolved(experiments.TrainConfig(task='walk', agent='takeover'))
  assert (resolved.num_envs, resolved.num_steps, resolved.hidden) == (256, 16_000_000, (64, 64))
  given = experiments.resolved(experiments.TrainConfig(task='walk', agent='takeover', num_envs=32))
  assert given.num_envs == 32
  assert experiments.resolved(experiments.TrainConfig()).num_envs == 64  # ppo has no sizes.


def test_block_alternate_fine_tunes_fixed_heading_primitives_and_sees_the_tilt(primitive_files,
                                                                               tmp_path):
  from agents.methods import block_alternate  # pylint: disable=g-import-not-at-top
  config = experiments.TrainConfig(
      task='goto', agent='block_alternate', num_envs=2, num_workers=0,
      workdir=str(tmp_path / 'run'), eval_episodes=0,
      primitives=os.path.dirname(primitive_files['walk_pos_x']),
      learner_overrides={'num_cycles': 1, 'rl_steps': 64, 'samples_per_primitive': 16,
                         'regression_epochs': 1, 'general_hidden': '16x16',
                         'general_orientation': 'tilt'})
  path = experiments.train(config, progress=False)
  keys = torch.load(path, weights_only=True)['network_config']['obs_keys']
  assert 'torso_gravity' in keys and 'torso_orientation' not in keys and 'command' in keys
  with pytest.raises(ValueError, match='general_orientation must be one of'):
    block_alternate.BlockAlternateConfig(general_orientation='yaw').validate()
