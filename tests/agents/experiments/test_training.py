"""agents/experiments/training.py: on-policy runs with the learner overlapping the actor
(--overlap)."""

import csv
import os

import pytest
import torch

from agents import experiments
from agents import policies


def _config(workdir, **overrides):
  settings = dict(task='walk_pos_x', num_steps=3 * 8 * 16, num_envs=8, num_workers=1,
                  workdir=str(workdir), eval_episodes=0, overlap=True, hidden=(16, 16),
                  learner_overrides={'rollout_length': 16, 'num_epochs': 1})
  settings.update(overrides)
  return experiments.TrainConfig(**settings)


def _rows(path):
  with open(path) as f:
    return list(csv.DictReader(f))


def test_an_overlapped_run_learns_from_every_rollout_and_saves_after_the_last(tmp_path):
  path = experiments.train(_config(tmp_path / 'run'), progress=False)
  rows = _rows(tmp_path / 'run' / 'learner.csv')
  # Three rollouts of 8 x 16 steps: three updates, the last one waited for before the save.
  assert [int(r['learner_updates']) for r in rows] == [1, 2, 3]
  state = torch.load(tmp_path / 'run' / 'checkpoint.pt', weights_only=True)
  assert state['learner']['num_updates'] == 3
  assert policies.load_policy(path) is not None


def test_an_overlapped_run_is_the_same_twice(tmp_path):
  first = experiments.train(_config(tmp_path / 'a'), progress=False)
  second = experiments.train(_config(tmp_path / 'b'), progress=False)
  one, two = (torch.load(p, weights_only=True) for p in (first, second))
  for key in one['state_dict']:
    torch.testing.assert_close(one['state_dict'][key], two['state_dict'][key], rtol=0, atol=0)


@pytest.mark.parametrize('noise', [{'noise_obs': 0.1}, {'noise_hidden': 0.1}])
def test_overlap_refuses_injected_noise(tmp_path, noise):
  with pytest.raises(ValueError, match='--overlap cannot inject'):
    experiments.train(_config(tmp_path / 'run', **noise), progress=False)
  assert not os.path.exists(tmp_path / 'run' / 'policy.pt')


@pytest.mark.parametrize('agent,task', [('sac', 'walk_pos_x'), ('selector', 'goto')])
def test_overlap_is_refused_by_agents_that_cannot_overlap(tmp_path, agent, task):
  with pytest.raises(ValueError, match='--overlap is for the on-policy agents .*ppo'):
    experiments.train(_config(tmp_path / 'run', agent=agent, task=task), progress=False)
  assert not os.path.exists(tmp_path / 'run')
