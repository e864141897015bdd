"""agents/experiments/runner.py: `train` runs a method to a controller file (selector and flat,
on goto)."""

import csv
import math

import numpy as np
import pytest

from agents import experiments
from agents import policies
from agents.policies import primitives
from agents.utils import checkpointing
import locogen_suite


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
