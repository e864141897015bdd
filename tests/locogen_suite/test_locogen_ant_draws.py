"""locogen_suite/locogen_ant.py's random draws, tested as distributions: over many draws with a
fixed seed, their range, their moments and how they fill the circle, each with a tolerance of
several standard errors of that many draws.

The joystick's curriculum stages and kicks are drawn in tests/locogen_suite/test_locogen_ant_joystick.py;
start-state sampling in tests/locogen_suite/test_locogen_ant_start_states.py.
"""

import math

import numpy as np

import locogen_suite

_EPISODES = 2000


def _env(task, **kwargs):
  return locogen_suite.load('locogen_ant', task, task_kwargs=dict(kwargs, random=11))


def _fills_the_circle(angles, bins=8):
  """Every octant holds its share to within 25 % (about 5 standard errors at 2000 draws), and
  the mean direction is near zero (a standard error of 1 / sqrt(2 n))."""
  angles = np.asarray(angles)
  counts, _ = np.histogram(angles, bins=bins, range=(-math.pi, math.pi))
  limit = 4 / math.sqrt(2 * len(angles))
  return (counts.min() > 0.75 * len(angles) / bins and counts.max() < 1.25 * len(angles) / bins
          and abs(np.mean(np.cos(angles))) < limit and abs(np.mean(np.sin(angles))) < limit)


def test_walk_headings_are_uniform_on_the_circle():
  env = _env('walk')
  headings = []
  for _ in range(_EPISODES):
    env.reset()
    headings.append(env.task.heading)
  assert min(headings) >= -math.pi and max(headings) <= math.pi
  assert _fills_the_circle(headings)


def test_goto_goals_are_uniform_in_angle_and_distance():
  env = _env('goto', goal_distance=(2.0, 6.0))
  goals = []
  for _ in range(_EPISODES):
    env.reset()
    goals.append(env.physics.goal_position())
  goals = np.array(goals)
  distance = np.linalg.norm(goals, axis=1)
  assert distance.min() >= 2.0 and distance.max() <= 6.0
  # Uniform in [2, 6]: mean 4 and std 4 / sqrt(12) = 1.155; the mean's standard error is 0.026.
  assert abs(distance.mean() - 4.0) < 0.1 and abs(distance.std() - 4 / math.sqrt(12)) < 0.06
  assert np.mean(distance < 3.0) > 0.2 and np.mean(distance > 5.0) > 0.2  # Both ends, 1/4 each.
  assert _fills_the_circle(np.arctan2(goals[:, 1], goals[:, 0]))


def test_the_start_yaw_is_uniform_on_the_circle():
  env = _env('walk_pos_x')
  yaws = []
  for _ in range(_EPISODES):
    env.reset()
    w, _, _, z = env.physics.data.qpos[3:7]
    yaws.append(2 * math.atan2(z, w))
  yaws = np.angle(np.exp(1j * np.array(yaws)))  # Wrapped to (-pi, pi].
  assert _fills_the_circle(yaws)


def test_joystick_commands_change_at_exponential_times_with_uniform_headings():
  env = _env('joystick', time_limit=float('inf'))
  task = env.task
  env.reset()
  previous, last_change, gaps, headings, speeds = task.velocity_command, 0, [], [], []
  for step in range(1, 60_001):  # 3,000 s: about 1,000 changes at a mean of 3 s.
    task.after_step(env.physics)
    command = task.velocity_command
    if np.any(command != previous):
      gaps.append(step - last_change)
      last_change, previous = step, command
      speed = np.linalg.norm(command)
      speeds.append(speed)
      if speed:
        headings.append(math.atan2(command[1], command[0]))
  gaps = np.array(gaps) * 0.05  # Seconds.
  # Exponential with a mean of 3 s (geometric in steps): its std equals its mean; 1,000 gaps give
  # a standard error of 0.1 s. A change to the same command (a repeat stand) is not seen: 15 % of
  # 15 % of changes, which lengthens the mean seen by about 2 %.
  assert abs(gaps.mean() - 3.0) < 0.35 and abs(gaps.std() - gaps.mean()) < 0.5
  assert np.mean(gaps > 6.0) > 0.08  # e^-2 = 13.5 % of the gaps are longer than twice the mean.
  speeds = np.array(speeds)
  # Stand shares: 15 % drawn, minus the repeats that are not seen.
  assert 0.09 < np.mean(speeds == 0) < 0.19
  assert 0.38 < np.mean(np.isclose(speeds, 3.0)) < 0.55
  assert speeds.max() <= 3.0 + 1e-9
  assert _fills_the_circle(headings)
