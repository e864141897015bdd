"""The generalising methods' mechanics: selector, block-alternate, policy files and compare."""

import csv
import math
import os

import dm_env
from dm_env import specs
import numpy as np
import pytest
import torch

import agents
import locogen_suite
from agents import actors
from agents import adders
from agents.utils import checkpointing
from agents import environment_loop
from agents import experiments
from agents import networks
from agents.envs import observations
from agents import policies
from agents.policies import primitives
from agents.experiments import run_directory
from agents.envs import vector_env
from agents.comparison import protocols
from agents.learners import ppo
from agents.learners import regression
from agents.methods import block_alternate
from agents.methods import selector
from agents.methods import selector_environment
from agents.methods import steer


def _ant_policy(seed, hidden=(16, 16)):
  env = locogen_suite.load('locogen_ant', 'walk_pos_x')
  spec = env.observation_spec()
  keys = tuple(k for k in spec if k != 'command')
  torch.manual_seed(seed)
  policy = networks.GaussianPolicy(networks.NetworkConfig(
      keys, networks.observation_size(spec, keys), 8, hidden=hidden))
  with torch.no_grad():  # Non-trivial weights and normaliser, so stacking errors would show.
    for p in policy.mean.parameters():
      p.normal_(0, 0.5)
    policy.normalizer.mean.normal_(0, 1)
    policy.normalizer.var.uniform_(0.5, 2)
  return policies.PolicyFunction(policy, {})


@pytest.fixture(name='primitive_files')
def _primitive_files(tmp_path):
  folder = tmp_path / 'primitives'
  for i, task in enumerate(primitives.PRIMITIVE_TASKS):
    policies.save_policy(str(folder / f'{task}.pt'), _ant_policy(i).policy, {'task': task})
  return policies.primitive_paths(str(folder), primitives.PRIMITIVE_TASKS)


def test_stacked_primitives_match_each_policy_in_one_pass():
  functions = {f'p{i}': _ant_policy(i) for i in range(3)}
  stacked = primitives.StackedPrimitives.from_policies(functions)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 1})
  single = env.reset().observation
  batch = {k: np.stack([v, v * 0.5]) for k, v in single.items()}
  np.testing.assert_allclose(stacked.actions(single),
                             [f.actions(single) for f in functions.values()], atol=1e-5)
  np.testing.assert_allclose(stacked.actions(batch),
                             [f.actions(batch) for f in functions.values()], atol=1e-5)


def test_stack_refuses_mixed_architectures():
  with pytest.raises(ValueError, match='one architecture'):
    primitives.StackedPrimitives.from_policies({'a': _ant_policy(0), 'b': _ant_policy(1, hidden=(8,))})


@pytest.mark.parametrize('action, expected', [
    ([0, 0.7], (None, 0.7)), ([1, 0.7], (0, 0.7)), ([4, 0.2], (3, 0.2)),
    ([3.6, 1.5], (3, 1.0)), ([-2, -1], (None, 0.0)), ([9, 0.5], (3, 0.5))])
def test_selector_action_decoding(action, expected):
  assert selector_environment.decode(np.array(action, float), 4) == expected


def test_compose_scales_the_chosen_primitive_and_do_nothing_is_zero():
  actions = np.arange(4 * 8, dtype=float).reshape(4, 8) / 32
  np.testing.assert_array_equal(selector_environment.compose(actions, [2, 0.5]), 0.5 * actions[1])
  np.testing.assert_array_equal(selector_environment.compose(actions, [0, 1.0]), np.zeros(8))


def _selector_env(primitive_files, act_every, **task_kwargs):
  stacked = primitives.StackedPrimitives.from_policies({t: policies.load_policy(p) for t, p in primitive_files.items()})
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs=dict(task_kwargs, random=0))
  return selector_environment.SelectorEnvironment(env, stacked, act_every), env, stacked


def test_selector_environment_holds_each_choice_for_act_every_steps(primitive_files):
  selector, inner, stacked = _selector_env(primitive_files, act_every=3)
  assert selector.action_spec().maximum.tolist() == [4.0, 1.0]
  timestep = selector.reset()
  # Replay the same choice by hand on a twin environment: the rewards must agree.
  twin = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  twin_step = twin.reset()
  for _ in range(4):
    timestep = selector.step(np.array([2.0, 0.6]))
    rewards = []
    for _ in range(3):
      twin_step = twin.step(0.6 * stacked.actions(twin_step.observation)[1])
      rewards.append(twin_step.reward)
    assert selector.control_steps == 3
    assert timestep.reward == pytest.approx(np.mean(rewards))
    np.testing.assert_allclose(timestep.observation['joint_angles'],
                               twin_step.observation['joint_angles'])
  assert inner.physics.data.time == pytest.approx(12 * inner.control_timestep())


def test_selector_environment_ends_inside_a_hold(primitive_files):
  selector, _, _ = _selector_env(primitive_files, act_every=4, time_limit=0.25)  # 5 steps.
  selector.reset()
  assert selector.step(np.array([0.0, 1.0])).mid() and selector.control_steps == 4
  last = selector.step(np.array([0.0, 1.0]))
  assert last.last() and selector.control_steps == 1
  assert selector.step(np.array([0.0, 1.0])).first()


def test_hybrid_policy_log_prob_and_deterministic_action():
  config = networks.NetworkConfig(('x',), 3, 2, hidden=(8,))
  policy = selector.HybridPolicy(config, num_choices=5)
  obs = torch.randn(6, 3)
  action, log_prob = policy.sample(obs)
  distribution = policy.distribution(obs)
  assert action.shape == (6, 2) and set(action[:, 0].tolist()) <= {0., 1., 2., 3., 4.}
  torch.testing.assert_close(distribution.log_prob(action).sum(-1), log_prob)
  logits, scale = policy._heads(obs)  # pylint: disable=protected-access
  torch.testing.assert_close(policy(obs), torch.stack([logits.argmax(-1).float(), scale], -1))
  assert distribution.entropy().shape == (6, 2)


class _ChoiceEnv(dm_env.Environment):
  """A bandit over [choice, scale]: choice 3 pays the scale, every other choice pays 0."""

  def __init__(self, index=0):
    self._t = 0

  def reset(self):
    self._t = 0
    return dm_env.restart({'x': np.zeros(1)})

  def step(self, action):
    if self._t >= 4:
      return self.reset()
    self._t += 1
    choice, scale = selector_environment.decode(action, 4)
    reward = float(np.clip(scale, 0, 1)) if choice == 2 else 0.0
    step = dm_env.truncation if self._t >= 4 else dm_env.transition
    return step(reward, {'x': np.zeros(1)})

  def observation_spec(self):
    return {'x': specs.Array((1,), np.float64)}

  def action_spec(self):
    return specs.BoundedArray((2,), np.float64, [0.0, 0.0], [4.0, 1.0])


def test_ppo_trains_a_hybrid_policy_to_pick_and_scale():
  torch.manual_seed(0)
  config = ppo.PPOConfig(rollout_length=8, num_epochs=4, num_minibatches=2, learning_rate=3e-3,
                         reward_scale=1.0, anneal_learning_rate=False)
  adder = adders.RolloutAdder(config.rollout_length)
  network = networks.NetworkConfig(('x',), 1, 2, hidden=(16,))
  make_policy = lambda config: selector.HybridPolicy(config, num_choices=5)
  learner = ppo.PPOLearner(network, adder, config, make_policy=make_policy)
  actor = actors.GaussianActor(make_policy(network), learner, adder,
                               action_spec=_ChoiceEnv().action_spec())
  actor.update()
  from agents import agent as agent_lib  # pylint: disable=g-import-not-at-top
  env = vector_env.batched(_ChoiceEnv, 16)
  environment_loop.EnvironmentLoop(env, agent_lib.Agent(actor, learner, adder)).run(
      num_steps=6000)
  choice, scale = learner.policy(torch.zeros(1, 1))[0].tolist()
  assert choice == 3 and scale > 0.9, (choice, scale)


def test_selector_and_steer_files_load_as_goto_policies(primitive_files, tmp_path):
  network = networks.NetworkConfig(('joint_angles', 'command'), 10, 2, hidden=(8,))
  path = str(tmp_path / 'runs' / 'selector.pt')
  selector.save(path, selector.HybridPolicy(network, num_choices=5), primitive_files, act_every=2)
  steer_path = str(tmp_path / 'steer.pt')
  steer.save(steer_path, primitive_files, goal_radius=0.5)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  for loaded in (policies.load_policy(path), policies.load_policy(steer_path)):
    timestep = env.reset()
    for _ in range(5):
      action = loaded(timestep)
      assert action.shape == (8,) and np.all(np.abs(action) <= 1)
      timestep = env.step(action)


def test_selector_file_refuses_a_replaced_primitive(primitive_files, tmp_path):
  network = networks.NetworkConfig(('joint_angles',), 8, 2, hidden=(8,))
  path = str(tmp_path / 'selector.pt')
  selector.save(path, selector.HybridPolicy(network, num_choices=5), primitive_files, act_every=2)
  policies.save_policy(primitive_files['walk_neg_y'], _ant_policy(9).policy)
  with pytest.raises(checkpointing.CheckpointError, match='SHA-256'):
    policies.load_policy(path)


def test_selector_function_holds_its_choice(primitive_files, tmp_path):
  network = networks.NetworkConfig(('joint_angles',), 8, 2, hidden=(8,))
  path = str(tmp_path / 'selector.pt')
  selector.save(path, selector.HybridPolicy(network, num_choices=5), primitive_files, act_every=3)
  loaded = policies.load_policy(path)
  calls = []
  select = loaded.select
  loaded.select = lambda observation: calls.append(1) or select(observation)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  timestep = env.reset()
  for _ in range(7):
    timestep = env.step(loaded(timestep))
  assert len(calls) == 3  # Steps 0, 3 and 6.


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


class _BanditEnv(dm_env.Environment):
  """One-dimensional actions, constant reward: only a penalty can move the policy."""

  def __init__(self, index=0):
    self._t = 0

  def reset(self):
    self._t = 0
    return dm_env.restart(self._obs())

  def _obs(self):
    return {'x': np.zeros(1), 'command': np.ones(2)}

  def step(self, action):
    if self._t >= 8:
      return self.reset()
    self._t += 1
    return (dm_env.truncation if self._t >= 8 else dm_env.transition)(1.0, self._obs())

  def observation_spec(self):
    return {'x': specs.Array((1,), np.float64), 'command': specs.Array((2,), np.float64)}

  def action_spec(self):
    return specs.BoundedArray((1,), np.float64, -1.0, 1.0)


def _penalised_primitive_action(weight, general_action):
  torch.manual_seed(0)
  general = networks.GaussianPolicy(networks.NetworkConfig(('x', 'command'), 3, 1, hidden=(4,)))
  with torch.no_grad():  # The general policy says `general_action` everywhere.
    general.mean.out.weight.zero_()
    general.mean.out.bias.fill_(general_action)
  config = ppo.PPOConfig(rollout_length=8, num_epochs=4, num_minibatches=2, learning_rate=3e-3,
                         reward_scale=1.0, anneal_learning_rate=False)
  adder = adders.RolloutAdder(config.rollout_length)
  learner = ppo.PPOLearner(networks.NetworkConfig(('x',), 1, 1, hidden=(8,)), adder, config)
  recorder, _ = block_alternate.penalized_adder(adder, learner.policy, general, weight, 'mean',
                                                capacity=40_000)
  actor = actors.GaussianActor(learner.policy, variable_source=learner, adder=recorder,
                               action_spec=_BanditEnv().action_spec())
  from agents import agent as agent_lib  # pylint: disable=g-import-not-at-top
  env = vector_env.batched(_BanditEnv, 16)
  loop = environment_loop.EnvironmentLoop(env, agent_lib.Agent(actor, learner, adder))
  loop.run(num_steps=4000)
  inputs, targets = recorder.data()
  assert inputs.shape[1] == 3 and len(inputs) == len(targets)  # pi's inputs include the command.
  with torch.no_grad():
    return float(learner.policy(torch.zeros(1, 1))[0, 0])


def test_block_alternate_penalty_pulls_the_primitive_towards_the_general_policy():
  # The reward is constant, so only the penalty says where to go; the same seed goes to either
  # target.
  assert _penalised_primitive_action(1.0, 0.6) == pytest.approx(0.6, abs=0.12)
  assert _penalised_primitive_action(1.0, -0.5) == pytest.approx(-0.5, abs=0.12)


def test_penalty_is_the_squared_distance_times_the_weight():
  np.testing.assert_allclose(block_alternate.penalty([[1, 0], [0, 0]], [[0, 0], [0, 2]], 0.5),
                             [0.5, 2.0])


def test_regression_fits_the_targets():
  torch.manual_seed(0)
  policy = networks.GaussianPolicy(networks.NetworkConfig(('x',), 3, 2, hidden=(32,)))
  inputs = torch.randn(2000, 3) * 3 + 1
  targets = torch.tanh(inputs[:, :2] * 0.3 - inputs[:, 2:] * 0.2)
  with torch.no_grad():
    before = float((policy(inputs) - targets).pow(2).sum(-1).mean())
  loss = regression.regress(policy, inputs.numpy(), targets.numpy(), epochs=40, batch_size=128,
                            learning_rate=3e-3)
  assert loss < 0.01 < before, (loss, before)


def test_block_alternate_settings_are_checked():
  with pytest.raises(ValueError, match='regression_target'):
    block_alternate.BlockAlternateConfig(regression_target='median').validate()
  defaults = block_alternate.BlockAlternateConfig()
  with pytest.raises(ValueError, match='Unknown BlockAlternateConfig field'):
    run_directory.override(defaults, {'lambda': '1'})
  assert run_directory.override(defaults, {'general_hidden': '64x32'}).general_hidden == (64, 32)


def test_compare_rows_cover_their_sets_with_enough_episodes():
  compass = protocols.episodes_of('compass', 100, 0, 0.05)
  assert len(compass) >= 100 and len({e[2] for e in compass}) == 8
  headings = protocols.episodes_of('headings', 100, 0, 0.05)
  assert len(headings) >= 100 and len({e[2] for e in headings}) == 24
  far = protocols.episodes_of('far', 100, 0, 0.05)
  assert far[0][0]['goal_distance'] == (8.0, 12.0)


def test_heading_error_of_known_paths():
  assert protocols.heading_error([[0, 0], [1, 1]], np.pi / 4) == pytest.approx(0)
  assert protocols.heading_error([[0, 0], [-1, 0]], 0.0) == pytest.approx(np.pi)
  assert protocols.heading_error([[0, 0], [0, -2]], np.pi * 2) == pytest.approx(np.pi / 2)


def test_moving_goal_row_jumps_the_goal_twice():
  [(kwargs, jump, _)] = protocols.episodes_of('moving', 1, 0, 0.05)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs=dict(kwargs, random=0))
  env.reset()
  goals = []
  for step in range(450):
    jump(env, step)
    goals.append(tuple(env.physics.goal_position()))
  assert len(set(goals)) == 3
  assert goals[199] != goals[200] and goals[399] != goals[400]


_PRETRAINED = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'agents',
                           'pretrained')


@pytest.mark.parametrize('name', ['goto_steer', 'goto_selector', 'goto_flat', 'walk_flat',
                                  'goto_block_alternate'])
def test_pretrained_controller_turns_towards_a_moved_goal(name):
  """What dragging the goal in the viewer does, without a screen: move the mocap goal in code."""
  policy = agents.load_policy(os.path.join(_PRETRAINED, f'{name}.pt'))
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'goal': (6.0, 0.0), 'random': 3})
  timestep = env.reset()
  for _ in range(40):  # 2 s towards +x.
    timestep = env.step(policy(timestep))
  physics = env.physics
  start = physics.torso_position()[:2].copy()
  new_goal = start + [0.0, 6.0]  # Now the goal is to the ant's left, in world +y.
  physics.set_goal_position(new_goal)
  timestep = timestep._replace(observation=env.task.get_observation(physics))
  for _ in range(80):  # 4 s.
    timestep = env.step(policy(timestep))
    assert not timestep.last()
  moved = physics.torso_position()[:2] - start
  assert physics.goal_distance() < 6.0 - 2.0, moved  # It closed at least 2 m of the 6.
  angle = math.degrees(math.atan2(moved[1], moved[0]))
  assert 45 < angle < 135, angle  # And it went mostly along +y, not on along +x.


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


@pytest.mark.parametrize('agent, kind, steps_per_update', [
    ('selector', 'selector', 64 * 2 * 3),  # 64 choices x 2 environments x act_every 3.
    ('flat', 'gaussian', 64 * 2),
])
def test_short_training_run_writes_a_goto_controller(agent, kind, steps_per_update, tmp_path):
  workdir = tmp_path / agent
  config = experiments.TrainConfig(task='goto', agent=agent, num_envs=2, num_workers=0,
                                  num_steps=2000, hidden=(16, 16), workdir=str(workdir),
                                  eval_episodes=0)
  path = experiments.train(config, progress=False)
  state = checkpointing.load(str(workdir / 'checkpoint.pt'))
  assert state['counter']['steps'] >= 2000
  assert state['updates'] == state['learner']['num_updates'] >= 2000 // steps_per_update - 1
  rows = list(csv.DictReader(open(workdir / 'learner.csv')))
  assert len(rows) == state['updates'] and all(math.isfinite(float(r['policy_loss']))
                                                for r in rows)
  saved = checkpointing.load(path)
  assert saved['kind'] == kind
  if agent == 'selector':  # Its primitives were copied beside it, where references must be.
    assert sorted(r['path'] for r in saved['primitives']) == sorted(
        f'{task}.pt' for task in primitives.PRIMITIVE_TASKS)
  policy = policies.load_policy(path)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  timestep = env.reset()
  for _ in range(6):
    action = policy(timestep)
    assert action.shape == (8,) and np.all(np.abs(action) <= 1)
    timestep = env.step(action)
