"""agents/comparison/controllers.py: the planner as one of compare's controllers, with no file."""

import pytest


def test_compare_runs_the_planner_as_a_controller_with_no_file():
  from agents.comparison import controllers  # pylint: disable=g-import-not-at-top
  from agents.comparison import measure  # pylint: disable=g-import-not-at-top
  tiny = 'num_samples=8,horizon=0.3,num_knots=3'
  controller = controllers.PlannerController(tiny, nthread=1)
  assert controller.config()['num_samples'] == 8 and controller.config()['nthread'] == 1
  # Reused results are keyed on the options (and the planner's source).
  assert controller.digest != controllers.PlannerController('num_samples=16').digest
  assert controller.digest == controllers.PlannerController(tiny, nthread=1).digest
  with pytest.raises(ValueError, match='horizon'):
    controllers.PlannerController('horizon=-1').load()
  metrics, records = measure.run_row(controller, 'train', 1, 0)
  assert metrics['episodes'] == 1 and len(records) == 1 and 'success_rate' in metrics
  assert measure.runtime_cost(controller, calls=40) > 0
