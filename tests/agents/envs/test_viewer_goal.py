"""agents/envs/viewer_goal.py: the goal dragged in the viewer stays on the floor."""

import numpy as np
import pytest

from agents.envs import viewer_goal
import locogen_suite


@pytest.mark.filterwarnings('ignore:.*DISPLAY')  # dm_control.viewer imports GLFW; no window here.
def test_viewer_keeps_the_dragged_goal_on_the_floor():
  from dm_control.viewer import runtime  # pylint: disable=g-import-not-at-top
  env = locogen_suite.load('locogen_ant', 'goto',
                           task_kwargs={'random': 0, 'time_limit': float('inf')})
  seen = []

  def policy(time_step):
    seen.append(env.physics.data.mocap_pos[0].copy())
    return np.zeros(8)
  viewer_runtime = runtime.Runtime(env, viewer_goal.keep_goal_on_floor(env, policy))
  viewer_runtime.tick(0.0, False)  # Starts the episode.
  data = env.physics.data
  height, orientation = data.mocap_pos[0, 2], data.mocap_quat[0].copy()
  for _ in range(3):  # As a Ctrl+right-drag (up and off the floor) and a rotation would leave it.
    data.mocap_pos[0] = [2.0, -1.0, 0.7]
    data.mocap_quat[0] = [0.5, 0.5, 0.5, 0.5]
    viewer_runtime.single_step()
  np.testing.assert_array_equal(seen[-1], [2.0, -1.0, height])
  np.testing.assert_array_equal(data.mocap_quat[0], orientation)
  np.testing.assert_array_equal(env.physics.goal_position(), [2.0, -1.0])
  assert viewer_runtime.state == runtime.State.RUNNING  # No time limit.
