"""agents/methods/takeover.py: a run writes the walker and four primitive files of one network,
on walk only.

Walk's heading turns are tested in tests/locogen_suite/test_locogen_ant_turns.py, and the
FixedHeading primitives in tests/agents/policies/test_wrappers.py.
"""

import pytest
import torch

from agents import experiments
from agents.methods import takeover
import locogen_suite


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


def test_takeover_runs_on_walk_and_walk_rough_only(tmp_path):
  config = experiments.TrainConfig(task='walk_pos_x', agent='takeover', workdir=str(tmp_path))
  with pytest.raises(ValueError, match="runs on the tasks \\['walk', 'walk_rough'\\]"):
    experiments.train(config, progress=False)
