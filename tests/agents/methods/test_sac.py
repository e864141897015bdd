"""agents/methods/sac.py: a tiny --agent=sac run of run.py writes a loadable squashed-Gaussian
policy, and resumes."""

import os
import subprocess
import sys

import numpy as np

import agents
import locogen_suite
from tests import helpers

_REPO = helpers.REPO
_TINY = ['--task=walk_pos_x', '--agent=sac', '--num_envs=2', '--num_workers=0', '--network=16,16',
         '--eval_episodes=0', '--learner=warmup_steps=200,batch_size=32']


def _run(workdir, *args):
  return subprocess.run([sys.executable, os.path.join(_REPO, 'agents', 'run.py'), *_TINY,
                         f'--workdir={workdir}', *args], capture_output=True, text=True,
                        cwd=_REPO, timeout=300, env=dict(os.environ, MUJOCO_GL='egl'))


def _steps(workdir):
  with open(os.path.join(workdir, 'learner.csv')) as f:
    header, *rows = f.read().splitlines()
  column = header.split(',').index('steps')
  return [int(float(row.split(',')[column])) for row in rows]


def test_sac_run_learns_saves_and_resumes(tmp_path):
  workdir = tmp_path / 'run'
  first = _run(workdir, '--num_steps=600')
  assert first.returncode == 0, first.stderr
  before = _steps(workdir)
  assert before and before[-1] <= 600  # It updated after the warm-up.
  second = _run(workdir, '--num_steps=1000', '--resume')
  assert second.returncode == 0, second.stderr
  assert 'resumed at step' in second.stdout
  after = _steps(workdir)
  assert after[-1] > before[-1] and after == sorted(after)  # Steps only increase.

  policy = agents.load_policy(str(workdir / 'policy.pt'))
  env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 0})
  action = policy(env.reset())
  assert action.shape == (8,) and np.all(np.abs(action) <= 1)
