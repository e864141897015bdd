"""agents/evaluate.py from the command line: the table of run.py, and JSON on request.

What --policy resolves to is tested in tests/agents/policies/test_pretrained.py, the episodes and
metrics in test_episode.py, and --video, --camera and --size in tests/agents/utils/test_video.py.
"""

import json
import os
import subprocess
import sys

from tests import helpers

_REPO = helpers.REPO


def _python(*args, **kwargs):
  return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                        cwd=kwargs.pop('cwd', _REPO), timeout=kwargs.pop('timeout', 240), **kwargs)


def test_evaluate_prints_the_table_of_run_py_and_json_on_request(tmp_path):
  args = ['-m', 'agents.evaluate', '--policy=walk_pos_x', '--episodes=1',
          '--task_kwargs={"time_limit": 0.5}']
  result = _python(*args, cwd=str(tmp_path))  # A pretrained name, from outside the repo.
  assert result.returncode == 0, result.stderr[-2000:]
  lines = result.stdout.strip().splitlines()
  assert lines[0] == 'evaluation of walk_pos_x on walk_pos_x (deterministic, 1 episodes, seed 0):'
  assert '              episodes: 1' in lines and any('mean_speed: ' in line for line in lines)
  as_json = _python(*args, '--json=-', cwd=str(tmp_path))
  assert as_json.returncode == 0, as_json.stderr[-2000:]
  metrics = json.loads(as_json.stdout)
  assert metrics['episodes'] == 1 and metrics['policy'] == 'walk_pos_x'


def test_evaluate_records_a_policy_file_in_the_repository_by_its_relative_path(tmp_path):
  out = tmp_path / 'metrics.json'
  result = _python('-m', 'agents.evaluate', '--episodes=1', '--task_kwargs={"time_limit": 0.1}',
                   f'--policy={os.path.join(helpers.PRETRAINED, "walk_pos_x.pt")}',
                   f'--json={out}', cwd=str(tmp_path))
  assert result.returncode == 0, result.stderr[-2000:]
  assert json.loads(out.read_text())['policy'] == os.path.join('agents', 'pretrained',
                                                               'walk_pos_x.pt')
