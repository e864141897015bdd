"""agents/comparison/protocols.py: compare's rows (their episodes), and the metrics of a change of
command."""

import math

import numpy as np
import pytest

from agents.comparison import protocols
import locogen_suite


def test_compare_rows_cover_their_sets_with_enough_episodes():
  compass = protocols.episodes_of('compass', 100, 0, 0.05)
  assert len(compass) >= 100 and len({e[2] for e in compass}) == 8
  headings = protocols.episodes_of('headings', 100, 0, 0.05)
  assert len(headings) >= 100 and len({e[2] for e in headings}) == 24
  far = protocols.episodes_of('far', 100, 0, 0.05)
  assert far[0][0]['goal_distance'] == (8.0, 12.0)


def test_heading_error_of_known_paths():
  assert protocols.heading_error([[0, 0], [1, 1]], np.pi / 4) == pytest.approx(0)
  assert protocols.heading_error([[0, 0], [-1, 0]], 0.0) == pytest.approx(np.pi)
  assert protocols.heading_error([[0, 0], [0, -2]], np.pi * 2) == pytest.approx(np.pi / 2)


def test_moving_goal_row_jumps_the_goal_twice():
  [(kwargs, jump, _)] = protocols.episodes_of('moving', 1, 0, 0.05)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs=dict(kwargs, random=0))
  env.reset()
  goals = []
  for step in range(450):
    jump(env, step)
    goals.append(tuple(env.physics.goal_position()))
  assert len(set(goals)) == 3
  assert goals[199] != goals[200] and goals[399] != goals[400]


def test_turn_and_stand_rows_cover_every_heading_and_turn():
  turn = protocols.episodes_of('turn', 100, 0, 0.05)
  assert len(turn) == 24 * 6 and len({label for _, _, label in turn}) == 144
  stand = protocols.episodes_of('stand', 100, 0, 0.05)
  assert len(stand) == 120 and len({label for _, _, label in stand}) == 24


def test_change_metrics_measure_recovery_and_stopping():
  dt = 0.05
  turn = protocols.get('turn')
  t = np.arange(121) * dt
  # 2 m/s along +x for 3 s, then 2 m/s along +y at once: recovered by the first full window.
  path = np.where(t[:, None] <= 3.0, np.stack([2 * t, 0 * t], 1),
                  np.stack([6 + 0 * t, 2 * (t - 3)], 1))
  metrics = protocols.change_metrics(path, turn, (0.0, math.pi / 2), dt)
  assert metrics['speed_before'] == pytest.approx(2.0)
  assert metrics['recovery_time'] == pytest.approx(0.5)
  # Never turning: never recovered.
  straight = np.stack([2 * t, 0 * t], 1)
  assert protocols.change_metrics(straight, turn, (0.0, math.pi / 2), dt)['recovery_time'] is None
  stand = protocols.get('stand')
  t = np.arange(141) * dt
  # Slowing linearly from 2 m/s to rest over 1 s after the change at 3 s, then still.
  x = np.where(t <= 3, 2 * t, np.where(t <= 4, 6 + 2 * (t - 3) - (t - 3) ** 2, 7.0))
  metrics = protocols.change_metrics(np.stack([x, 0 * x], 1), stand, 0.0, dt)
  assert 0.8 <= metrics['stop_time'] <= 1.3
  assert metrics['final_speed'] == pytest.approx(0.0)
  walking = np.stack([2 * t, 0 * t], 1)
  assert protocols.change_metrics(walking, stand, 0.0, dt)['stop_time'] is None


def _kicks(before_step, steps=200):
  """The velocity change each step's `before_step` made, on a goto episode at rest."""
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  env.reset()
  kicks = {}
  for step in range(steps):
    env.physics.data.qvel[:] = 0.0
    before_step(env, step)
    velocity = env.physics.data.qvel[:2].copy()
    if np.any(velocity):
      kicks[step] = velocity
      # The observation the policy then sees holds the kick (the sensors were recomputed).
      local = env.task.get_observation(env.physics)['torso_velocity']
      assert np.linalg.norm(local[:2]) == pytest.approx(1.0, abs=1e-6)
  return kicks


def test_the_push_row_kicks_by_1_m_s_every_2_s_the_same_for_every_method():
  episodes = protocols.episodes_of('push', 100, 0, 0.05)
  assert len(episodes) == 100 and 'push' not in [
      row for row in protocols.ROWS if protocols.get(row).goto_rows]
  first = _kicks(episodes[0][1])
  assert sorted(first) == [40, 80, 120, 160]  # Every 2 s, none at the start.
  np.testing.assert_allclose(np.linalg.norm(list(first.values()), axis=1), 1.0)
  again = _kicks(protocols.episodes_of('push', 100, 0, 0.05)[0][1])
  for step, velocity in first.items():
    np.testing.assert_array_equal(again[step], velocity)  # Another method: the same kicks.
  other = _kicks(episodes[1][1])
  assert not np.allclose(other[40], first[40])  # Each episode draws its own directions.
  angles = [math.atan2(v[1], v[0]) for i in range(0, 100, 4)
            for v in _kicks(episodes[i][1], 41).values()]
  counts, _ = np.histogram(angles, bins=4, range=(-np.pi, np.pi))
  assert counts.min() >= 2  # 25 kicks: every quadrant (a quadrant empty: p < 0.1 %).


def test_the_terrain_rows_run_their_own_tasks_outside_the_default_and_the_goto_falls():
  assert protocols.TERRAIN_ROWS == ('rough_gentle', 'rough_hard', 'obstacles')
  assert not set(protocols.TERRAIN_ROWS) & set(protocols.ROWS)
  assert [protocols.get(row).task for row in protocols.TERRAIN_ROWS] == [
      'goto_rough', 'goto_rough', 'goto_obstacles']
  assert not any(protocols.get(row).goto_rows for row in protocols.TERRAIN_ROWS)
  assert protocols.expand(['terrain', 'train', 'obstacles']) == protocols.TERRAIN_ROWS + ('train',)
  assert protocols.expand(['all']) == protocols.ROWS + protocols.TERRAIN_ROWS
  from locogen_suite import locogen_ant  # pylint: disable=g-import-not-at-top
  for row, level in (('rough_gentle', 'gentle'), ('rough_hard', 'hard')):
    [(kwargs, _, _)] = set((tuple(k.items()), b, l) for k, b, l in
                           protocols.episodes_of(row, 3, 0, 0.05))
    assert dict(kwargs) == {'roughness': locogen_ant.ROUGHNESS[level]}
  protocol = protocols.Protocol('custom', 'a level of its own', task='goto_rough',
                                task_kwargs=(('roughness', 0.3),))
  assert protocols.get(protocol) is protocol
  assert protocols.episodes_of(protocol, 2, 0, 0.05)[0][0] == {'roughness': 0.3}
