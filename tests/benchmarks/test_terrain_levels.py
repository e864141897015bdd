"""benchmarks/terrain_levels.py: the rule that names the rough ground's two levels, and a run."""

import json
import subprocess
import sys

from tests import helpers

terrain_levels = helpers.load_script('benchmarks/terrain_levels.py')


def test_gentle_is_the_roughest_above_90_and_hard_the_smoothest_below_50():
  success = {0.0: 0.98, 0.1: 0.95, 0.2: 0.91, 0.25: 0.84, 0.3: 0.92, 0.4: 0.5, 0.45: 0.48,
             0.5: 0.6, 0.6: 0.2}
  # Not the first level to drop under the bar: the largest that still holds it (0.3), and the
  # smallest under 50 % (0.45; 0.4 is at 50 %, not under it).
  assert terrain_levels.levels(success) == (0.3, 0.45)
  assert terrain_levels.levels({0.0: 0.8, 0.1: 0.6}) == (None, None)
  assert terrain_levels.levels({0.0: 0.95, 0.1: 0.4}) == (0.0, 0.1)


def test_the_script_measures_each_level_and_writes_its_figures(tmp_path):
  out = tmp_path / 'levels.json'
  result = subprocess.run([sys.executable, 'benchmarks/terrain_levels.py', '--roughness=0,0.3',
                           '--episodes=2', '--workers=1', f'--out={out}'], cwd=helpers.REPO,
                          capture_output=True, text=True, timeout=300, check=False)
  assert result.returncode == 0, result.stderr
  figures = json.loads(out.read_text())
  assert figures['policy'] == 'agents/pretrained/walk_takeover.pt'
  assert set(figures['levels']) == {'0', '0.3'}
  for level in figures['levels'].values():
    assert 0 <= level['success_rate'] <= 1 and 0 <= level['fall_rate'] <= 1
  assert 'gentle:' in result.stdout
  result = subprocess.run([sys.executable, 'benchmarks/terrain_levels.py', '--roughness=rough'],
                          cwd=helpers.REPO, capture_output=True, text=True, timeout=120,
                          check=False)
  assert result.returncode != 0 and 'must be numbers of metres' in result.stderr
