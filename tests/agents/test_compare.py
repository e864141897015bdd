"""agents/compare.py from the command line: missing policies and methods, in one line."""

import os
import subprocess
import sys

from tests import helpers

_REPO = helpers.REPO


def _python(*args, **kwargs):
  return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                        cwd=kwargs.pop('cwd', _REPO), timeout=kwargs.pop('timeout', 240), **kwargs)


_COMPARE = os.path.join(_REPO, 'agents', 'compare.py')


def test_compare_names_missing_policies_and_methods_in_one_line(tmp_path):
  result = _python(_COMPARE, f'--pretrained={tmp_path}', '--methods=steer')
  assert result.returncode != 0 and 'missing policy files' in result.stderr
  result = _python(_COMPARE, '--methods=oracle')
  assert result.returncode != 0 and 'valid methods' in result.stderr
  assert 'Traceback' not in result.stderr
  result = _python(_COMPARE, '--methods=mpc', '--mpc=horizon=-1')
  assert result.returncode != 0 and '--mpc: horizon must be positive' in result.stderr
  result = _python(_COMPARE, '--methods=mpc', '--planner_episodes=0')
  assert result.returncode != 0 and '--planner_episodes is 0' in result.stderr
  result = _python(_COMPARE, f'--pretrained={tmp_path}', '--planner_episodes=0')
  assert result.returncode != 0 and 'no policy files' in result.stderr
  assert 'Traceback' not in result.stderr
