"""agents/comparison/measure.py: the goto rows' fall rate, the rule that picks the best learned
goto controller, and the JSON record of a controller's rows."""

import json
import os

import pytest

from agents.comparison import measure
from tests import helpers


def _rows(train, far, compass, moving, falls=(0, 0, 0, 0), episodes=100):
  return {row: {'success_rate': success, 'fall_rate': fall, 'episodes': episodes}
          for row, success, fall in zip(('train', 'far', 'compass', 'moving'),
                                        (train, far, compass, moving), falls)}


def test_the_goto_fall_rate_weighs_each_row_by_its_episodes():
  rows = _rows(1, 1, 1, 1, falls=(0.1, 0.0, 0.0, 0.0))
  rows['train']['episodes'] = 300
  assert measure.goto_fall_rate(rows) == pytest.approx(30 / 600)
  assert measure.goto_fall_rate({'headings': {'fall_rate': 1.0, 'episodes': 5}}) is None


def test_the_best_goto_controller_has_the_fewest_falls_within_2_points_of_the_best_mean():
  results = {
      # Means 0.98, 0.965 and 0.9575; no controller leads every row.
      'best_mean': _rows(0.99, 0.99, 0.99, 0.95, falls=(0.02, 0.02, 0.02, 0.02)),
      'close_and_safe': _rows(0.97, 1.0, 0.99, 0.90, falls=(0.0, 0.01, 0.0, 0.0)),
      'safest_but_far_off': _rows(0.90, 0.99, 0.99, 0.95, falls=(0, 0, 0, 0)),
      'mpc': _rows(1, 1, 1, 1),
  }
  assert measure.best_goto_controller(results, exclude=('mpc',)) == 'close_and_safe'
  assert measure.best_goto_controller(results) == 'mpc'
  # A mean 2.25 points off is out.
  results['close_and_safe']['moving']['success_rate'] = 0.87
  assert measure.best_goto_controller(results, exclude=('mpc',)) == 'best_mean'
  assert measure.best_goto_controller({'partial': {'train': results['mpc']['train']}}) is None


def test_a_controller_record_names_its_policy_file_relative_to_the_repository(tmp_path):
  store = measure.ResultStore(str(tmp_path), seed=0)
  rows = _rows(1, 1, 1, 1)
  for given, recorded in ((os.path.join(helpers.PRETRAINED, 'goto_flat.pt'),
                           os.path.join('agents', 'pretrained', 'goto_flat.pt')),
                          ('runs/goto_flat_s0/policy.pt', 'runs/goto_flat_s0/policy.pt')):
    store.save('flat', given, '0' * 64, 100, rows, records={})
    for suffix in ('.json', '.records.json'):
      with open(store.path('flat', suffix)) as f:
        assert json.load(f)['policy'] == recorded
  assert store.saved('flat', '0' * 64, 100, rows=tuple(rows))['rows'] == rows
