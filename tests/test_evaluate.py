"""Evaluation metrics on hand-made trajectories with known answers, and on a real episode."""

import os
import shutil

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


def test_metrics_table_is_one_aligned_line_per_metric():
  table = evaluate.metrics_table({'episodes': 3, 'mean_speed': 1.23456, 'mean_time_to_reach': None,
                                  'policy_stats': {'real_time_factor': 0.5}}, 'evaluation:')
  assert table.splitlines() == ['evaluation:',
                                '              episodes: 3',
                                '            mean_speed: 1.235',
                                '    mean_time_to_reach: -',
                                '          policy_stats: real_time_factor=0.500']


def test_pretrained_controllers_resolve_by_name_from_any_folder(tmp_path, monkeypatch):
  import agents  # pylint: disable=g-import-not-at-top
  from agents import checkpointing  # pylint: disable=g-import-not-at-top
  from agents import policies  # pylint: disable=g-import-not-at-top
  monkeypatch.chdir(tmp_path)  # No agents/pretrained here.
  shipped = os.path.join(os.path.dirname(agents.__file__), 'pretrained', 'walk_flat.pt')
  assert policies.resolve('walk_flat') == policies.resolve('walk_flat.pt') == shipped
  assert agents.load_policy('walk_pos_x').metadata['task'] == 'walk_pos_x'
  # A file at the path wins over the name.
  shutil.copy(os.path.join(os.path.dirname(shipped), 'walk_neg_y.pt'), tmp_path / 'walk_flat.pt')
  assert policies.resolve('walk_flat.pt') == 'walk_flat.pt'
  assert agents.load_policy('walk_flat.pt').metadata['task'] == 'walk_neg_y'
  # Neither a file nor a name: one error, naming the pretrained controllers.
  for missing in ('walk_flt', 'runs/walk_flat', str(tmp_path / 'walk_pos_x.pt')):
    with pytest.raises(checkpointing.CheckpointError, match='No checkpoint at .*walk_flat, '):
      policies.resolve(missing)
