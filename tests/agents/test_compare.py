"""agents/compare.py from the command line: missing policies and methods, in one line."""

import json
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


def test_compare_runs_only_the_rows_asked_for_and_refuses_unknown_ones(tmp_path):
  out = tmp_path / 'out'
  result = _python(_COMPARE, '--methods=command', '--rows=push', '--episodes=2',
                   '--planner_episodes=0', '--video=false', '--switch_episodes=0', f'--out={out}')
  assert result.returncode == 0, result.stderr
  compared = json.loads((out / 'compare.json').read_text())
  rows = compared['results']['command']
  assert list(rows) == ['push'] and rows['push']['episodes'] == 2
  # The default --pretrained is an absolute path; the records name it relative to the repository.
  recorded = os.path.join('agents', 'pretrained', 'goto_command.pt')
  assert compared['policies'] == {'command': recorded}
  assert json.loads((out / 'methods' / 'command.json').read_text())['policy'] == recorded
  assert '| command' in (out / 'compare.md').read_text()
  result = _python(_COMPARE, '--methods=command', '--rows=push,uphill', f'--out={out}')
  assert result.returncode != 0 and "unknown rows ['uphill']" in result.stderr
  assert 'Traceback' not in result.stderr


def test_compare_runs_the_terrain_rows_as_a_group_with_their_own_table(tmp_path):
  out = tmp_path / 'out'
  result = _python(_COMPARE, '--methods=command', '--rows=terrain', '--episodes=1',
                   '--planner_episodes=0', '--video=false', '--switch_episodes=0', f'--out={out}')
  assert result.returncode == 0, result.stderr
  rows = json.loads((out / 'compare.json').read_text())['results']['command']
  assert list(rows) == ['rough_gentle', 'rough_hard', 'obstacles']
  table = (out / 'compare.md').read_text()
  assert '| method (terrain rows) | rough_gentle success | rough_gentle falls |' in table
  assert '| method | train success' not in table  # No flat row ran: no table of them.
