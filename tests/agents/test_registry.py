"""agents/registry.py: a method added as one module and one line runs through every CLI."""

import json
import os
import shutil
import subprocess
import sys
import textwrap

import pytest

from agents import registry
from agents.experiments import phased
from tests import helpers

_REPO = helpers.REPO

# A whole method: it writes a policy file of a kind it registers, which stands still.
_TOY_METHOD = textwrap.dedent('''
    import numpy as np
    from agents import policies

    NAME = 'toy'
    HELP = 'stands still (a test of the registry)'
    TASKS = ('goto',)
    PRESET = {}
    CONTROLLERS = {'toy': 'goto_toy.pt'}


    class StandStill:
      def __init__(self, metadata):
        self.metadata = metadata

      def __call__(self, time_step):
        return np.zeros(8)


    def load(path, state):
      return StandStill(state['metadata'])


    policies.kinds.register('toy', load)


    def procedure(config, run, progress=True):
      policies.save(run.policy_path, 'toy', metadata={'task': config.task, 'agent': NAME})
      return run.policy_path
''')


def _python(script, *args, env):
  return subprocess.run([sys.executable, os.path.join(_REPO, 'agents', script), *args],
                        capture_output=True, text=True, cwd=_REPO, env=env, timeout=300)


def test_a_new_method_runs_through_run_evaluate_and_compare(tmp_path):
  (tmp_path / 'toy_method.py').write_text(_TOY_METHOD)
  # The registration lines, for a module kept outside the repository: its method and its kind.
  env = dict(os.environ, LOCOGEN_METHODS='toy_method', LOCOGEN_POLICY_KINDS='toy_method',
             MUJOCO_GL='egl',
             PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get('PYTHONPATH', '')]))
  workdir = tmp_path / 'run'
  trained = _python('run.py', '--task=goto', '--agent=toy', f'--workdir={workdir}',
                    '--eval_episodes=1', env=env)
  assert trained.returncode == 0, trained.stderr
  assert json.loads((workdir / 'eval.json').read_text())['episodes'] == 1

  evaluated = _python('evaluate.py', f'--policy={workdir / "policy.pt"}', '--episodes=1',
                      '--json=-', env=env)
  assert evaluated.returncode == 0, evaluated.stderr
  assert json.loads(evaluated.stdout)['task'] == 'goto'

  pretrained = tmp_path / 'pretrained'
  pretrained.mkdir()
  shutil.copy(workdir / 'policy.pt', pretrained / 'goto_toy.pt')
  out = tmp_path / 'out'
  # --planner_episodes=0: the planner, which needs no file, is not what this test is about.
  compared = _python('compare.py', f'--pretrained={pretrained}', '--episodes=1', f'--out={out}',
                     '--video=false', '--workers=1', '--planner_episodes=0', env=env)
  assert compared.returncode == 0, compared.stderr
  results = json.loads((out / 'compare.json').read_text())['results']
  assert list(results) == ['toy']
  assert results['toy']['train']['success_rate'] == 0.0  # It never moves.


def test_every_registered_method_declares_its_interface():
  for name, module in registry.methods().items():
    assert module.NAME == name
    # A learning method's builder, a phased method's Learner, or a procedure of its own: one.
    entries = [callable(getattr(module, entry, None))
               for entry in ('builder', 'Learner', 'procedure')]
    assert sum(entries) == 1, name
    if entries[1]:
      assert issubclass(module.Learner, phased.Learner), name
    assert module.TASKS is None or all(isinstance(t, str) for t in module.TASKS)


def test_an_unknown_method_is_refused_with_the_valid_names():
  with pytest.raises(ValueError, match='valid agents:.*ppo'):
    registry.method('dqn')
