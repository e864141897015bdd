"""agents/comparison/switch.py: the switch protocol, end to end and in its counts."""

import json
import os
import subprocess
import sys

import pytest

from agents.comparison import switch
from agents.policies import primitives
from tests import helpers

ROOT = helpers.REPO
PRETRAINED = helpers.PRETRAINED


def _run(*args):
  return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True,
                        timeout=120, check=False)


def test_the_switch_protocol_runs_end_to_end(tmp_path):
  out = str(tmp_path / 'switch')
  done = _run('-m', 'agents.comparison.switch', f'--pretrained={PRETRAINED}', '--episodes=1',
              '--switch_time=0.2', '--duration=0.4', '--measure_time=0.1', f'--out={out}')
  assert done.returncode == 0, done.stderr
  with open(os.path.join(out, 'switch.json')) as f:
    results = json.load(f)
  names = list(primitives.PRIMITIVE_TASKS)
  assert list(results['primitives']) == names
  assert [(p['from'], p['to']) for p in results['pairs']] == [(a, b) for a in names for b in names]
  assert results['overall']['episodes'] == 12 and results['reference']['episodes'] == 4
  with open(os.path.join(out, 'switch.md')) as f:
    markdown = f.read()
  for name in names:
    assert f'| {name} | ' in markdown
  assert 'Overall, over the 12 switching pairs' in markdown
  assert markdown.strip() in done.stdout
  with open(os.path.join(out, 'switch.png'), 'rb') as f:
    assert f.read(8) == b'\x89PNG\r\n\x1a\n'


def test_switch_counts_falls_before_and_after_the_switch():
  pairs = [{'from': a, 'to': b, 'episodes': 10, 'falls': f + g, 'falls_before_switch': f,
            'falls_after_switch': g, 'speed_last': 2.0}
           for (a, b), (f, g) in {('i', 'i'): (1, 0), ('i', 'j'): (1, 2), ('j', 'i'): (0, 1),
                                  ('j', 'j'): (0, 0)}.items()]
  totals = switch.totals([p for p in pairs if p['from'] != p['to']])
  assert totals['falls'] == 4 and totals['episodes'] == 20
  assert totals['falls_after_switch'] == 3
  assert totals['fall_rate_after_switch'] == pytest.approx(3 / 19)


def test_switch_refuses_impossible_times():
  with pytest.raises(ValueError, match='switch_time < duration'):
    switch.run({}, switch_time=3.0, duration=2.0)
