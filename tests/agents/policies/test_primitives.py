"""agents/policies/primitives.py: StackedPrimitives, the four primitives as one batched
function, and what a selector's action makes of their actions."""

import numpy as np
import pytest

from agents import policies
from agents.policies import primitives
import locogen_suite
from tests.agents.helpers import ant_policy as _ant_policy
from tests.agents.helpers import primitive_files_of_one_network  # pylint: disable=unused-import


def test_stacked_primitives_match_each_policy_in_one_pass():
  functions = {f'p{i}': _ant_policy(i) for i in range(3)}
  stacked = primitives.StackedPrimitives.from_policies(functions)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 1})
  single = env.reset().observation
  batch = {k: np.stack([v, v * 0.5]) for k, v in single.items()}
  np.testing.assert_allclose(stacked.actions(single),
                             [f.actions(single) for f in functions.values()], atol=1e-5)
  np.testing.assert_allclose(stacked.actions(batch),
                             [f.actions(batch) for f in functions.values()], atol=1e-5)


def test_stack_refuses_mixed_architectures():
  with pytest.raises(ValueError, match='one architecture'):
    primitives.StackedPrimitives.from_policies({'a': _ant_policy(0), 'b': _ant_policy(1, hidden=(8,))})


def test_stacked_primitives_match_the_files(primitive_files):
  loaded = {task: policies.load_policy(path) for task, path in primitive_files.items()}
  stacked = primitives.StackedPrimitives.from_policies(loaded)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 1})
  time_step = env.reset()
  batch = []
  for _ in range(5):
    batch.append(time_step.observation)
    time_step = env.step(np.random.RandomState(0).uniform(-1, 1, 8))
  single = stacked.actions(time_step.observation)
  for k, task in enumerate(loaded):
    np.testing.assert_allclose(single[k], loaded[task].actions(time_step.observation), atol=1e-6)
  observation = {key: np.stack([o[key] for o in batch]) for key in batch[0]}
  actions = stacked.actions(observation)
  for k, task in enumerate(loaded):
    np.testing.assert_allclose(actions[k], loaded[task].actions(observation), atol=1e-6)


@pytest.mark.parametrize('action, expected', [
    ([0, 0.7], (None, 0.7)), ([1, 0.7], (0, 0.7)), ([4, 0.2], (3, 0.2)),
    ([3.6, 1.5], (3, 1.0)), ([-2, -1], (None, 0.0)), ([9, 0.5], (3, 0.5))])
def test_selector_action_decoding(action, expected):
  assert primitives.decode(np.array(action, float), 4) == expected


def test_compose_scales_the_chosen_primitive_and_do_nothing_is_zero():
  actions = np.arange(4 * 8, dtype=float).reshape(4, 8) / 32
  np.testing.assert_array_equal(primitives.compose(actions, [2, 0.5]), 0.5 * actions[1])
  np.testing.assert_array_equal(primitives.compose(actions, [0, 1.0]), np.zeros(8))
