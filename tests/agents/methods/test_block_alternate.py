"""agents/methods/block_alternate.py: the penalty towards the general policy, the settings, a
resumed run that is the uninterrupted one bit for bit, fixed-heading primitives."""

import csv
import os

import dm_env
from dm_env import specs
import numpy as np
import pytest
import torch

from agents import actors
from agents import adders
from agents import environment_loop
from agents import experiments
from agents import networks
from agents.envs import vector_env
from agents.experiments import overrides
from agents.learners import ppo
from agents.methods import block_alternate
from agents.utils import checkpointing
from tests.agents.helpers import primitive_files_of_one_network  # pylint: disable=unused-import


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


def test_block_alternate_settings_are_checked():
  with pytest.raises(ValueError, match='regression_target'):
    block_alternate.BlockAlternateConfig(regression_target='median').validate()
  defaults = block_alternate.BlockAlternateConfig()
  with pytest.raises(ValueError, match='Unknown BlockAlternateConfig field'):
    overrides.override(defaults, {'lambda': '1'})
  assert overrides.override(defaults, {'general_hidden': '64x32'}).general_hidden == (64, 32)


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


# ---------------------------------------------------------------------------------------------
# A resumed run against an uninterrupted one (issue 9, item 4).

def _block_alternate(workdir, resume=False):
  return experiments.TrainConfig(
      task='goto', agent='block_alternate', num_envs=2, num_workers=0, workdir=workdir,
      resume=resume, eval_episodes=0, learner_overrides={
          'num_cycles': 1, 'rl_steps': 128, 'samples_per_primitive': 16,
          'regression_epochs': 2, 'regression_batch_size': 32, 'general_hidden': '16x16'})


def _same(a, b):
  """Whether two checkpoint values are equal bit for bit."""
  return checkpointing.content_hash(a) == checkpointing.content_hash(b)


def _rows(path):
  with open(path, newline='') as f:
    return list(csv.DictReader(f))


def test_block_alternate_resumed_is_the_uninterrupted_run_bit_for_bit(tmp_path, monkeypatch,
                                                                      capsys):
  whole = str(tmp_path / 'whole')
  # The general policy starts from torch's ambient state, as in a fresh process: make it equal.
  torch.manual_seed(0)
  experiments.train(_block_alternate(whole), progress=False)

  # Interrupted (as by Ctrl-C) when the sixth phase starts, after five phases were saved.
  cut = str(tmp_path / 'cut')
  run = environment_loop.EnvironmentLoop.run
  calls = []

  def interrupted(self, *args, **kwargs):
    calls.append(1)
    if len(calls) == 6:
      raise KeyboardInterrupt
    return run(self, *args, **kwargs)
  monkeypatch.setattr(environment_loop.EnvironmentLoop, 'run', interrupted)
  torch.manual_seed(0)
  with pytest.raises(KeyboardInterrupt):
    experiments.train(_block_alternate(cut), progress=False)
  monkeypatch.setattr(environment_loop.EnvironmentLoop, 'run', run)
  saved = checkpointing.load(os.path.join(cut, 'checkpoint.pt'))
  assert saved['phases_done'] == 5 and saved['updates'] == 1
  capsys.readouterr()
  torch.manual_seed(123)  # Whatever the state at the start, the checkpoint's is continued.
  experiments.train(_block_alternate(cut, resume=True), progress=False)
  assert f'resumed at step {saved["counter"]["steps"]} (update 1)' in capsys.readouterr().out

  a = checkpointing.load(os.path.join(whole, 'checkpoint.pt'))
  b = checkpointing.load(os.path.join(cut, 'checkpoint.pt'))
  assert a['counter'] == b['counter'] and a['updates'] == b['updates'] == 4
  for key in ('general', 'learners', 'random', 'phases_done'):
    assert _same(a[key], b[key]), key
  assert _rows(os.path.join(whole, 'block_alternate.csv')) == _rows(
      os.path.join(cut, 'block_alternate.csv'))
