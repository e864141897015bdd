"""agents/methods/distill_seeded.py: the planner distilled through plans seeded by the network,
run end to end on a tiny budget."""

import csv
import os

import numpy as np
import pytest
import torch

import agents
from agents import experiments
from agents import policies
from agents.methods import distill_seeded
from agents.planning import labels
from agents.utils import checkpointing
import locogen_suite
from tests import helpers

_TINY = {'episodes_per_round': 2, 'episode_steps': 8, 'num_samples': 8, 'horizon': 0.3,
         'regression_epochs': 2, 'eval_episodes': 1}


def _config(workdir, resume=False, **overrides):
  return experiments.TrainConfig(task='goto', agent='distill_seeded', workdir=workdir,
                                 resume=resume, eval_episodes=0,
                                 learner_overrides=dict(_TINY, **overrides))


def _table(workdir):
  with open(os.path.join(workdir, 'distill_seeded.csv')) as f:
    return list(csv.DictReader(f))


def test_rounds_label_fit_and_resume_from_the_walker(tmp_path, capsys):
  workdir = str(tmp_path / 'run')
  experiments.train(_config(workdir, rounds=1), progress=False)
  table = _table(workdir)
  assert [row['round'] for row in table] == ['0', '1']  # The start network's row, then round 1.
  assert [int(row['labels']) for row in table] == [0, 16]
  assert 0 < float(table[1]['r2_before']) <= 1  # The walker already explains some of its labels.
  state = checkpointing.load(os.path.join(workdir, 'checkpoint.pt'))
  assert [len(x) for x in state['inputs']] == [16] and state['round'] == 1

  # Extended by a round: its labels join the window, and the network goes on from round 1's.
  capsys.readouterr()
  experiments.train(_config(workdir, resume=True, rounds=2), progress=False)
  assert 'resumed at step 16' in capsys.readouterr().out
  table = _table(workdir)
  assert [row['round'] for row in table] == ['0', '1', '2']
  state = checkpointing.load(os.path.join(workdir, 'checkpoint.pt'))
  assert [len(x) for x in state['inputs']] == [16, 16]
  assert os.path.isfile(os.path.join(workdir, 'policy_round1.pt'))
  assert os.path.isfile(os.path.join(workdir, 'policy_round2.pt'))
  assert np.all(np.abs(torch.cat(state['targets']).numpy()) <= 1)

  # The network is not the walker any more, but it started from it.
  walker = policies.network_of(policies.load_policy(os.path.join(helpers.PRETRAINED, 'walk_takeover.pt')))
  policy = agents.load_policy(os.path.join(workdir, 'policy.pt'))
  assert isinstance(policy, policies.GoalVelocity)
  assert (policy.radius, policy.slow_distance) == (0.0, 1.0)
  network = policies.network_of(policy)
  assert network.config == walker.config
  assert not all(torch.equal(a, b) for a, b in zip(network.state_dict().values(),
                                                    walker.state_dict().values()))
  # The walker's observation normaliser is kept: its weights were learnt on that scaling.
  assert torch.equal(network.normalizer.mean, walker.normalizer.mean)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  action = policy(env.reset())
  assert action.shape == (8,) and np.all(np.isfinite(action))
  assert policy.metadata['agent'] == 'distill_seeded'
  # Named relative to the repository, as the committed policy files are.
  assert policy.metadata['init_policy'] == os.path.join('agents', 'pretrained', 'walk_takeover.pt')


def test_a_run_killed_between_rounds_resumes_as_the_uninterrupted_one(tmp_path, monkeypatch,
                                                                      capsys):
  whole = str(tmp_path / 'whole')
  experiments.train(_config(whole, rounds=2), progress=False)
  # Interrupted (as by Ctrl-C) as the second round's labelling starts; then resumed.
  cut = str(tmp_path / 'cut')
  collect = labels.Collector.collect
  calls = []

  def interrupted(self, *args):
    calls.append(1)
    if len(calls) == 2:
      raise KeyboardInterrupt
    return collect(self, *args)
  monkeypatch.setattr(labels.Collector, 'collect', interrupted)
  with pytest.raises(KeyboardInterrupt):
    experiments.train(_config(cut, rounds=2), progress=False)
  monkeypatch.setattr(labels.Collector, 'collect', collect)
  assert checkpointing.load(os.path.join(cut, 'checkpoint.pt'))['round'] == 1
  capsys.readouterr()
  experiments.train(_config(cut, resume=True, rounds=2), progress=False)
  assert 'resumed at step 16 (update 1)' in capsys.readouterr().out

  a = checkpointing.load(os.path.join(whole, 'checkpoint.pt'))
  b = checkpointing.load(os.path.join(cut, 'checkpoint.pt'))
  for key in ('policy', 'round', 'labels', 'inputs', 'targets'):
    assert checkpointing.content_hash(a[key]) == checkpointing.content_hash(b[key]), key
  # Wall and planner times differ from run to run; everything else must not.
  timed = ('wall_seconds', 'planner_seconds')
  assert ([{k: v for k, v in row.items() if k not in timed} for row in _table(whole)] ==
          [{k: v for k, v in row.items() if k not in timed} for row in _table(cut)])


def test_a_start_without_one_network_is_refused(tmp_path):
  config = experiments.TrainConfig(
      task='goto', agent='distill_seeded', workdir=str(tmp_path / 'run'), eval_episodes=0,
      init_policy=os.path.join(helpers.PRETRAINED, 'goto_steer.pt'), learner_overrides=_TINY)
  with pytest.raises(ValueError, match='one network that reads a heading command'):
    experiments.train(config, progress=False)


def test_settings_are_checked():
  with pytest.raises(ValueError, match='window'):
    distill_seeded.DistillSeededConfig(window=0).validate()
  with pytest.raises(ValueError, match='slow_distance'):
    distill_seeded.DistillSeededConfig(slow_distance=0).validate()
  with pytest.raises(ValueError, match='temperature'):
    distill_seeded.DistillSeededConfig(temperature=0).validate()
  distill_seeded.DistillSeededConfig().validate()
