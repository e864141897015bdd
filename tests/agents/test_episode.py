"""agents/episode.py: the one episode runner, its observers, and the evaluation built on them."""

import numpy as np
import pytest

from agents import episode
import locogen_suite
from tests import fake_envs


class _Log(episode.Observer):
  """Writes every hook it sees to a shared list."""

  def __init__(self, name, calls):
    self._name, self._calls = name, calls

  def episode_start(self, env, timestep):
    self._calls.append((self._name, 'start', float(timestep.observation['t'][0])))

  def before_action(self, env, timestep):
    self._calls.append((self._name, 'before', float(timestep.observation['t'][0])))

  def after_step(self, env, timestep, action):
    self._calls.append((self._name, 'after', float(timestep.observation['t'][0]), action))

  def episode_end(self, env, timestep):
    self._calls.append((self._name, 'end', float(timestep.observation['t'][0])))
    return {'last': self._name, self._name: True}


def _walk(time_limit=0.25, **kwargs):
  return locogen_suite.load('locogen_ant', 'walk_pos_x',
                            task_kwargs=dict(kwargs, time_limit=time_limit, random=0))


def test_hooks_run_in_order_and_metrics_merge_in_order():
  calls = []
  metrics = episode.run_episode(lambda timestep: 10 * timestep.observation['t'],
                                fake_envs.CountingEnv(length=2),
                                [_Log('a', calls), _Log('b', calls)])
  assert [c[:3] for c in calls] == [
      ('a', 'start', 0), ('b', 'start', 0),
      ('a', 'before', 0), ('b', 'before', 0), ('a', 'after', 1), ('b', 'after', 1),
      ('a', 'before', 1), ('b', 'before', 1), ('a', 'after', 2), ('b', 'after', 2),
      ('a', 'end', 2), ('b', 'end', 2)]
  assert [float(c[3][0]) for c in calls if c[1] == 'after'] == [0, 0, 10, 10]  # The actions.
  assert metrics == {'last': 'b', 'a': True, 'b': True}  # A later observer's key wins.


def test_return_and_ending_of_a_termination():
  ending = episode.Ending()
  env = fake_envs.CountingEnv(length=5, terminate_at=3)
  env.physics = type('Physics', (), {'diverged': lambda self: False})()
  metrics = episode.run_episode(lambda timestep: np.zeros(1), env, [episode.Return(), ending])
  assert metrics == {'return': 1.0 + 2.0 + 3.0, 'fell': True, 'diverged': False, 'steps': 3}
  assert ending.terminated
  env.physics.diverged = lambda: True  # A divergence ends an episode, but is not a fall.
  assert episode.run_episode(lambda timestep: np.zeros(1), env, [ending])['fell'] is False
  assert ending.terminated
  # A time limit is neither.
  env = fake_envs.CountingEnv(length=2)
  env.physics = type('Physics', (), {'diverged': lambda self: False})()
  assert episode.run_episode(lambda timestep: np.zeros(1), env, [ending])['steps'] == 2
  assert not ending.terminated


def test_observers_read_the_physics_at_every_step():
  env = _walk()
  seen = []
  velocity, states = episode.CommandVelocity(), episode.States()
  forward = episode.CommandVelocity(direction=(1.0, 0.0))  # walk_pos_x's heading, in the world.

  class Watch(episode.Observer):
    def after_step(self, env, timestep, action):
      seen.append((env.physics.data.qpos.copy(), env.physics.data.qvel.copy(),
                   env.physics.horizontal_velocity()))

  metrics = episode.run_episode(lambda timestep: np.full(8, 0.3), env,
                                [velocity, forward, states, episode.Path(), Watch()])
  env.close()
  assert len(seen) == 5 == len(velocity.speeds) and metrics['path'].shape == (6, 2)
  np.testing.assert_array_equal(metrics['qpos'], [qpos for qpos, _, _ in seen])
  np.testing.assert_array_equal(metrics['qvel'], [qvel for _, qvel, _ in seen])
  assert velocity.speeds == [vx for _, _, (vx, _) in seen] == forward.speeds
  assert metrics['speed'] == pytest.approx(np.mean([vx for _, _, (vx, _) in seen]))
  assert metrics['drift'] == pytest.approx(np.mean([abs(vy) for _, _, (_, vy) in seen]))


def test_a_moved_goal_is_what_the_policy_and_the_distances_see():
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={
      'goal': (3.0, 0.0), 'time_limit': 0.25, 'random': 0})
  seen = []

  def move(env, step):
    if step == 2:
      env.physics.set_goal_position((0.0, 4.0))

  def policy(timestep):
    seen.append(env.physics.goal_distance())
    return np.zeros(8)

  goal = episode.GoalDistance()
  metrics = episode.run_episode(policy, env, [goal], before_step=move)
  assert metrics['distances'][:2] == pytest.approx([3.0, 3.0], abs=0.05)
  assert metrics['distances'][2:] == pytest.approx([4.0] * 4, abs=0.05)
  assert list(metrics['distances'][:5]) == seen  # Read where the policy acted.
  assert metrics['start_distance'] == metrics['distances'][0]
  assert metrics['final_distance'] == metrics['distances'][-1] and not metrics['success']
  env.close()


def test_frames_get_the_first_observation_and_every_step():
  class Recorder:
    def __init__(self):
      self.times = []

    def add(self, physics):
      self.times.append(round(physics.data.time, 6))

  env = _walk()
  recorder = Recorder()
  results = [episode.run_episode(lambda timestep: np.zeros(8), env,
                                 episode.evaluation_observers(env, recorder))
             for _ in range(2)]
  env.close()
  assert len(recorder.times) == 2 * 6 and recorder.times[0] == recorder.times[6] == 0.0
  assert set(results[0]) == {'return', 'speed', 'drift', 'fell', 'diverged', 'steps', 'path'}


def test_straight_walk_to_the_goal():
  # From (0, 0) straight to a goal at (2, 0) at 0.5 m per step; radius 0.5.
  positions = [(0.5 * t, 0.0) for t in range(6)]
  distances = [abs(2.0 - x) for x, _ in positions]
  metrics = episode.goal_metrics(positions, distances, 0.5, control_timestep=0.05)
  assert metrics['success'] and metrics['final_distance'] == pytest.approx(0.5)
  assert metrics['time_to_reach'] == pytest.approx(3 * 0.05)  # Within 0.5 m at step 3 (1.5 m).
  assert metrics['path_efficiency'] == pytest.approx(1.0)  # 1.5 m to cover, 1.5 m walked.


def test_detour_halves_the_efficiency_and_leaving_fails():
  # Goal at (2, 0): walk 1.5 m along +y and back, then 1.5 m along x, then walk away.
  positions = [(0, 0), (0, 1.5), (0, 0), (1.5, 0), (3.5, 0)]
  distances = [np.hypot(2 - x, y) for x, y in positions]
  metrics = episode.goal_metrics(positions, distances, 0.5, control_timestep=1.0)
  assert metrics['time_to_reach'] == pytest.approx(3.0)
  assert metrics['path_efficiency'] == pytest.approx(1.5 / 4.5)
  assert not metrics['success'] and metrics['final_distance'] == pytest.approx(1.5)


def test_never_reaching_the_goal():
  positions = [(0, 0), (-1, 0), (-2, 0)]
  distances = [5.0, 6.0, 7.0]
  metrics = episode.goal_metrics(positions, distances, 0.5, control_timestep=0.05)
  assert metrics['time_to_reach'] is None and not metrics['success']
  assert metrics['path_efficiency'] == pytest.approx(0.0)  # It walked 2 m and got farther.


def test_summarize_averages_and_counts_falls():
  results = [{'return': 1.0, 'speed': 2.0, 'drift': 0.1, 'fell': False, 'diverged': False},
             {'return': 3.0, 'speed': 1.0, 'drift': 0.3, 'fell': True, 'diverged': False}]
  metrics = episode.summarize(results)
  assert metrics['mean_return'] == 2.0 and metrics['mean_speed'] == 1.5
  assert metrics['mean_drift'] == pytest.approx(0.2) and metrics['fall_rate'] == 0.5
  assert metrics['slowest_speed'] == 1.0  # The slowest episode, not the first or the mean.


def test_evaluate_runs_a_real_goto_episode():
  still = lambda time_step: np.zeros(8)
  metrics, results = episode.evaluate(still, 'goto', {'goal': (0.1, 0.0), 'time_limit': 1},
                                      episodes=2, seed=0)
  # Standing still next to a goal 0.1 m away: success from the first step.
  assert metrics['success_rate'] == 1.0 and metrics['reach_rate'] == 1.0
  assert metrics['mean_time_to_reach'] == 0.0
  assert results[0]['steps'] == 20 and results[0]['distances'].shape == (21,)


def test_metrics_table_is_one_aligned_line_per_metric():
  table = episode.metrics_table({'episodes': 3, 'mean_speed': 1.23456, 'mean_time_to_reach': None,
                                 'policy_stats': {'real_time_factor': 0.5}}, 'evaluation:')
  assert table.splitlines() == ['evaluation:',
                                '              episodes: 3',
                                '            mean_speed: 1.235',
                                '    mean_time_to_reach: -',
                                '          policy_stats: real_time_factor=0.500']
