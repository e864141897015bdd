"""agents/methods/distill.py: DAgger over the planner, run end to end with a tiny planner and
budget."""

import json
import os
import subprocess
import sys

import numpy as np

import agents
from agents.utils import checkpointing
import locogen_suite
from tests import helpers

_REPO = helpers.REPO
_TINY = ['--task=goto', '--agent=distill', '--network=16,16', '--eval_episodes=0']
_SETTINGS = 'labels_per_iteration=40,num_samples=8,horizon=0.3,eval_episodes=1,regression_epochs=2'


def _run(workdir, *args):
  return subprocess.run([sys.executable, os.path.join(_REPO, 'agents', 'run.py'), *_TINY,
                         f'--workdir={workdir}', *args], capture_output=True, text=True,
                        cwd=_REPO, timeout=300, env=dict(os.environ, MUJOCO_GL='egl'))


def _rows(workdir):
  with open(os.path.join(workdir, 'distill.csv')) as f:
    return f.read().splitlines()[1:]


def test_distill_labels_regresses_and_resumes_with_its_dataset(tmp_path):
  workdir = tmp_path / 'run'
  first = _run(workdir, f'--learner=iterations=1,{_SETTINGS}')
  assert first.returncode == 0, first.stderr
  assert len(_rows(workdir)) == 1
  # Extended by one iteration: the 40 labels of the first are kept, and 40 more are added.
  second = _run(workdir, '--resume', f'--learner=iterations=2,{_SETTINGS}')
  assert second.returncode == 0, second.stderr
  assert 'resumed at step 40' in second.stdout
  rows = _rows(workdir)
  assert [int(row.split(',')[0]) for row in rows] == [1, 2]
  state = checkpointing.load(str(workdir / 'checkpoint.pt'))
  assert state['inputs'].shape[0] == state['targets'].shape[0] == 80
  assert np.all(np.abs(state['targets'].numpy()) <= 1)  # Planner actions, in the control range.

  policy = agents.load_policy(str(workdir / 'policy.pt'))
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  action = policy(env.reset())
  assert action.shape == (8,) and np.all(np.isfinite(action))
  assert json.loads(json.dumps(policy.metadata))['agent'] == 'distill'
