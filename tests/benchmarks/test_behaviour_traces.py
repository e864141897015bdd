"""benchmarks/behaviour_traces.py: how two traces are compared, bit for bit or within a tolerance."""


import numpy as np

from tests import helpers

behaviour_traces = helpers.load_script('benchmarks/behaviour_traces.py')


def _log(*rows):
  return np.asarray([['update', 'policy_loss', 'stage']] + [list(r) for r in rows]).astype(str)


def test_numbers_differ_relative_to_at_least_one():
  a, b = np.array([1.0, 200.0, 0.001]), np.array([1.0 + 1e-7, 200.0 + 2e-4, 0.0])
  # 1e-7 / 1; 2e-4 / 200 = 1e-6; 0.001 / max(1, 0) = 1e-3.
  assert behaviour_traces.difference(a, b) == np.float64(1e-3)
  assert behaviour_traces.difference(a[:2], b[:2]) == np.float64(abs(a[1] - b[1]) / b[1])


def test_a_log_compares_its_numbers_and_asks_its_text_to_be_equal():
  before = _log(('0', '-0.0538866431', 'warm'), ('1', '-0.02', 'warm'))
  after = _log(('0', '-0.0538866509', 'warm'), ('1', '-0.02', 'warm'))
  gap = behaviour_traces.difference(after, before)
  assert 7e-9 < gap < 9e-9
  renamed = _log(('0', '-0.0538866431', 'pushes'), ('1', '-0.02', 'warm'))
  assert behaviour_traces.difference(renamed, before) == np.inf
  assert behaviour_traces.difference(after[:2], before) == np.inf  # Fewer rows.


def test_compare_lists_what_exceeds_the_tolerance_and_anything_missing():
  before = {'a': np.zeros(3), 'b': np.ones(2), 'gone': np.zeros(1)}
  after = {'a': np.zeros(3), 'b': np.array([1.0, 1.0 + 3e-7]), 'new': np.zeros(1)}
  assert behaviour_traces.compare(after, before) == [
      ('gone', np.inf), ('new', np.inf), ('b', behaviour_traces.difference(after['b'], before['b']))]
  assert behaviour_traces.compare(after, before, tolerance=1e-6) == [('gone', np.inf),
                                                                      ('new', np.inf)]
  assert [k for k, _ in behaviour_traces.compare(after, before, tolerance=1e-7)] == [
      'gone', 'new', 'b']
