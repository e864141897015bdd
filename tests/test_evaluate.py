"""Evaluation metrics on hand-made trajectories with known answers, and on a real episode."""

import numpy as np
import pytest

from agents import evaluate


def test_straight_walk_to_the_goal():
  # From (0, 0) straight to a goal at (2, 0) at 0.5 m per step; radius 0.5.
  positions = [(0.5 * t, 0.0) for t in range(6)]
  distances = [abs(2.0 - x) for x, _ in positions]
  metrics = evaluate.goal_metrics(positions, distances, 0.5, control_timestep=0.05)
  assert metrics['success'] and metrics['final_distance'] == pytest.approx(0.5)
  assert metrics['time_to_reach'] == pytest.approx(3 * 0.05)  # Within 0.5 m at step 3 (1.5 m).
  assert metrics['path_efficiency'] == pytest.approx(1.0)  # 1.5 m to cover, 1.5 m walked.


def test_detour_halves_the_efficiency_and_leaving_fails():
  # Goal at (2, 0): walk 1.5 m along +y and back, then 1.5 m along x, then walk away.
  positions = [(0, 0), (0, 1.5), (0, 0), (1.5, 0), (3.5, 0)]
  distances = [np.hypot(2 - x, y) for x, y in positions]
  metrics = evaluate.goal_metrics(positions, distances, 0.5, control_timestep=1.0)
  assert metrics['time_to_reach'] == pytest.approx(3.0)
  assert metrics['path_efficiency'] == pytest.approx(1.5 / 4.5)
  assert not metrics['success'] and metrics['final_distance'] == pytest.approx(1.5)


def test_never_reaching_the_goal():
  positions = [(0, 0), (-1, 0), (-2, 0)]
  distances = [5.0, 6.0, 7.0]
  metrics = evaluate.goal_metrics(positions, distances, 0.5, control_timestep=0.05)
  assert metrics['time_to_reach'] is None and not metrics['success']
  assert metrics['path_efficiency'] == pytest.approx(0.0)  # It walked 2 m and got farther.


def test_summarize_averages_and_counts_falls():
  results = [{'return': 1.0, 'speed': 2.0, 'drift': 0.1, 'fell': False, 'diverged': False},
             {'return': 3.0, 'speed': 1.0, 'drift': 0.3, 'fell': True, 'diverged': False}]
  metrics = evaluate.summarize(results)
  assert metrics['mean_return'] == 2.0 and metrics['mean_speed'] == 1.5
  assert metrics['mean_drift'] == pytest.approx(0.2) and metrics['fall_rate'] == 0.5


def test_evaluate_runs_a_real_goto_episode():
  still = lambda time_step: np.zeros(8)
  metrics, results = evaluate.evaluate(still, 'goto', {'goal': (0.1, 0.0), 'time_limit': 1},
                                       episodes=2, seed=0)
  # Standing still next to a goal 0.1 m away: success from the first step.
  assert metrics['success_rate'] == 1.0 and metrics['reach_rate'] == 1.0
  assert metrics['mean_time_to_reach'] == 0.0
  assert results[0]['steps'] == 20
