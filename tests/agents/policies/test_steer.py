"""agents/policies/steer.py: the scripted `steer` controller's choices."""

import math

import dm_env
import numpy as np
import pytest

from agents.policies import steer
import locogen_suite


def _observation(yaw, goal_vector_world):
  c, s = math.cos(yaw), math.sin(yaw)
  orientation = np.array([c, -s, 0, s, c, 0, 0, 0, 1.0])
  x, y = goal_vector_world
  return {'torso_orientation': orientation, 'command': np.array([c * x + s * y, c * y - s * x])}


def _constant(value):
  return lambda time_step: np.full(8, value)


_PRIMITIVES = {name: _constant(i + 1) for i, name in enumerate(locogen_suite.HEADINGS)}


@pytest.mark.parametrize('yaw', [0.0, 1.0, -2.5])
@pytest.mark.parametrize('goal, expected', [
    ((5, 0.5), 'walk_pos_x'), ((-4, 1), 'walk_neg_x'), ((0.3, 3), 'walk_pos_y'),
    ((-1, -6), 'walk_neg_y')])
def test_steer_picks_the_primitive_closest_to_the_goal_direction(yaw, goal, expected):
  observation = _observation(yaw, goal)
  heading = steer.goal_heading(observation)
  assert math.cos(heading) == pytest.approx(goal[0] / math.hypot(*goal))
  assert math.sin(heading) == pytest.approx(goal[1] / math.hypot(*goal))
  controller = steer.Steer(_PRIMITIVES)
  assert controller.choose(observation) == expected
  action = controller(dm_env.transition(0.0, observation))
  np.testing.assert_array_equal(action, _PRIMITIVES[expected](None))


def test_steer_does_nothing_inside_the_goal_radius():
  controller = steer.Steer(_PRIMITIVES, goal_radius=0.5)
  observation = _observation(0.7, (0.2, -0.3))
  assert controller.choose(observation) is None
  np.testing.assert_array_equal(controller(dm_env.transition(0.0, observation)), np.zeros(8))


def test_goal_heading_matches_the_environment():
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'goal': (-3.0, 4.0), 'random': 3})
  observation = env.reset().observation
  x, y = env.physics.goal_vector()
  heading = steer.goal_heading(observation)
  assert math.cos(heading) == pytest.approx(x / math.hypot(x, y), abs=1e-6)
  assert math.sin(heading) == pytest.approx(y / math.hypot(x, y), abs=1e-6)


def test_steer_rejects_unknown_primitives():
  with pytest.raises(ValueError, match='walk_pos_x'):
    steer.Steer({'walk_diagonally': _constant(0)})
