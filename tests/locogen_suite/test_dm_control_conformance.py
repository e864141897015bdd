"""locogen_suite/locogen_ant.py under dm_control's own suite tests, run unchanged over its tasks.

`suite_test.SuiteTest` is parameterised at import time over `dm_control.suite.ALL_TASKS` (and
REWARD_VIZ). We import it while those tuples hold only locogen's tasks, so that this file tests our
domains and does not spend minutes re-testing every stock domain. The test bodies are dm_control's.
"""

import sys
from unittest import mock

from absl.testing import absltest
from dm_control import suite

import locogen_suite

# dm_control 1.0.27's suite_test imports the `mock` backport, which dm_control does not install
# (1.0.53's uses unittest.mock); the backport is unittest.mock's API, so that stands in for it.
sys.modules.setdefault('mock', mock)

_OURS = locogen_suite.ALL_TASKS
with mock.patch.object(suite, 'ALL_TASKS', _OURS), \
     mock.patch.object(suite, 'REWARD_VIZ', tuple(t for t in suite.REWARD_VIZ if t in _OURS)):
  from dm_control.suite import suite_test  # pylint: disable=g-import-not-at-top


class LocogenSuiteTest(suite_test.SuiteTest):
  """dm_control's SuiteTest over locogen's tasks."""


def test_every_task_is_registered_and_benchmarked():
  # Strictest checks in SuiteTest (reward range, +-1 control range) apply to benchmarking tasks.
  assert set(_OURS) <= set(suite.ALL_TASKS)
  assert set(_OURS) <= set(suite.BENCHMARKING)
  assert len(suite.ALL_TASKS) == sum(len(t) for t in suite.TASKS_BY_DOMAIN.values())


if __name__ == '__main__':
  absltest.main()
