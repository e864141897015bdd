"""agents/methods/distill.py: DAgger over the planner, run end to end with a tiny planner and
budget."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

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


def test_distill_killed_mid_iteration_keeps_its_labels_and_goes_on_from_them(tmp_path,
                                                                             monkeypatch, capsys):
  from agents import experiments  # pylint: disable=g-import-not-at-top
  from agents.planning import planner  # pylint: disable=g-import-not-at-top

  def config(resume=False):
    return experiments.TrainConfig(
        task='goto', agent='distill', workdir=str(tmp_path / 'run'), resume=resume,
        eval_episodes=0, hidden=(16, 16), learner_overrides={
            'iterations': 2, 'labels_per_iteration': 40, 'num_samples': 8, 'horizon': 0.3,
            'eval_episodes': 1, 'regression_epochs': 2})
  # Interrupted (as by Ctrl-C) at the 50th label: the tenth of the second iteration.
  plan = planner.MPCPolicy.__call__
  calls = []

  def interrupted(self, time_step):
    calls.append(1)
    if len(calls) == 50:
      raise KeyboardInterrupt
    return plan(self, time_step)
  monkeypatch.setattr(planner.MPCPolicy, '__call__', interrupted)
  with pytest.raises(KeyboardInterrupt):
    experiments.train(config(), progress=False)
  monkeypatch.setattr(planner.MPCPolicy, '__call__', plan)
  # Saved as it stopped: the first iteration done, and the second's first nine labels.
  state = checkpointing.load(str(tmp_path / 'run' / 'checkpoint.pt'))
  assert (state['iteration'], state['labels'], state['inputs'].shape[0]) == (1, 49, 49)
  assert os.path.isfile(tmp_path / 'run' / 'policy.pt')
  capsys.readouterr()
  experiments.train(config(resume=True), progress=False)
  assert 'resumed at step 49 (update 1)' in capsys.readouterr().out
  state = checkpointing.load(str(tmp_path / 'run' / 'checkpoint.pt'))
  assert (state['iteration'], state['labels'], state['inputs'].shape[0]) == (2, 80, 80)
  assert [int(row.split(',')[0]) for row in _rows(tmp_path / 'run')] == [1, 2]
