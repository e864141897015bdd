"""agents/methods/block_alternate_to.py: Algorithm 1 with the planner as expert, run end to end on
a tiny budget."""

import csv
import os

import numpy as np
import pytest
import torch

import agents
from agents import experiments
from agents import policies
from agents import registry
from agents.methods import block_alternate_to
from agents.utils import checkpointing
import locogen_suite


def _config(workdir, resume=False, **overrides):
  return experiments.TrainConfig(
      task='goto', agent='block_alternate_to', workdir=workdir, resume=resume,
      eval_episodes=0, learner_overrides=dict({
          'num_cycles': 2, 'labels_per_task': 12, 'num_samples': 8, 'horizon': 0.3,
          'regression_epochs': 2, 'general_hidden': '16x16', 'eval_seconds': 0.5,
          'eval_goto_episodes': 1}, **overrides))


def _rows(path):
  with open(path) as f:
    # Wall times differ from run to run; everything else must not.
    header, *rows = [line.split(',') for line in f.read().splitlines()]
    drop = {header.index('wall_seconds'), header.index('planner_real_time_factor')}
    return [[v for i, v in enumerate(row) if i not in drop] for row in rows]


def test_labels_couple_regress_and_resume_bit_for_bit(tmp_path, monkeypatch, capsys):
  whole = str(tmp_path / 'whole')
  torch.manual_seed(0)  # The network starts from torch's ambient state, as in a fresh process.
  experiments.train(_config(whole), progress=False)
  rows = _rows(os.path.join(whole, 'block_alternate_to.csv'))
  assert len(rows) == 8  # 2 cycles of 4 primitives.
  with open(os.path.join(whole, 'block_alternate_to.csv')) as f:
    table = list(csv.DictReader(f))
  # The fit's columns are there, filled in on each cycle's last row only.
  assert [row['speed_between'] != 'nan' for row in table] == [False, False, False, True] * 2
  state = checkpointing.load(os.path.join(whole, 'checkpoint.pt'))
  assert state['labels'] == 8 * 12 and sorted(state['data']) == sorted(locogen_suite.HEADINGS)
  assert all(len(x) == len(y) == 24 for x, y in state['data'].values())

  # Killed as the sixth phase starts, after five were saved; then resumed.
  cut = str(tmp_path / 'cut')
  label = block_alternate_to._label  # pylint: disable=protected-access
  calls = []

  def interrupted(*args, **kwargs):
    calls.append(1)
    if len(calls) == 6:
      raise KeyboardInterrupt
    return label(*args, **kwargs)
  monkeypatch.setattr(block_alternate_to, '_label', interrupted)
  torch.manual_seed(0)
  with pytest.raises(KeyboardInterrupt):
    experiments.train(_config(cut), progress=False)
  monkeypatch.setattr(block_alternate_to, '_label', label)
  assert checkpointing.load(os.path.join(cut, 'checkpoint.pt'))['phases_done'] == 5
  capsys.readouterr()
  torch.manual_seed(123)  # Whatever the ambient state, the checkpoint's network is continued.
  experiments.train(_config(cut, resume=True), progress=False)
  assert 'resumed at step 60' in capsys.readouterr().out
  resumed = checkpointing.load(os.path.join(cut, 'checkpoint.pt'))
  assert checkpointing.content_hash(resumed['general']) == checkpointing.content_hash(
      state['general'])
  assert checkpointing.content_hash(resumed['data']) == checkpointing.content_hash(state['data'])
  assert _rows(os.path.join(cut, 'block_alternate_to.csv')) == rows

  policy = agents.load_policy(os.path.join(whole, 'policy.pt'))
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  action = policy(env.reset())
  assert action.shape == (8,) and np.all(np.isfinite(action))
  assert policy.metadata['agent'] == 'block_alternate_to'


def test_cycle_zero_plans_alone_and_later_cycles_are_coupled(tmp_path):
  workdir = str(tmp_path / 'run')
  experiments.train(_config(workdir, prior_cost=0.5), progress=False)
  header, *rows = [line.split(',') for line in
                   open(os.path.join(workdir, 'block_alternate_to.csv')).read().splitlines()]
  costs = [float(row[header.index('prior_cost')]) for row in rows]
  assert costs == [0.0] * 4 + [0.5] * 4


def test_settings_are_checked():
  with pytest.raises(ValueError, match='student_probability'):
    block_alternate_to.BlockAlternateTOConfig(student_probability=1.5).validate()
  with pytest.raises(ValueError, match='prior_cost'):
    block_alternate_to.BlockAlternateTOConfig(prior_cost=-1).validate()
  block_alternate_to.BlockAlternateTOConfig().validate()


def _with_recipe(config):
  return experiments.config.with_recipe(config, registry.method(config.agent))


def test_seeded_labels_start_from_the_walker(tmp_path):
  workdir = str(tmp_path / 'run')
  config = _with_recipe(experiments.TrainConfig(
      task='goto', agent='block_alternate_to', workdir=workdir, eval_episodes=0,
      recipe='seeded', learner_overrides={
          'num_cycles': 1, 'labels_per_task': 6, 'num_samples': 8, 'horizon': 0.3,
          'regression_epochs': 2, 'eval_seconds': 0.5, 'eval_goto_episodes': 1}))
  assert config.init_policy.endswith('walk_takeover.pt')
  experiments.train(config, progress=False)
  with open(os.path.join(workdir, 'block_alternate_to.csv')) as f:
    table = list(csv.DictReader(f))
  assert [float(row['prior_cost']) for row in table] == [0.0] * 4  # The seeding couples instead.
  walker = policies.network_of(policies.load_policy(config.init_policy))
  trained = policies.network_of(agents.load_policy(os.path.join(workdir, 'policy.pt')))
  assert trained.config == walker.config  # pi is the walker's network, fine-tuned.
  assert torch.equal(trained.normalizer.mean, walker.normalizer.mean)
  state = checkpointing.load(os.path.join(workdir, 'checkpoint.pt'))
  assert all(len(x) == 6 for x, _ in state['data'].values())


def test_seeded_labels_need_a_known_kind():
  with pytest.raises(ValueError, match='labels must be one of'):
    block_alternate_to.BlockAlternateTOConfig(labels='best').validate()
