"""locogen_suite/locogen_ant.py's joystick task: a velocity command that changes mid-episode.

What drives goto with it is tested beside its own modules: policies.GoalVelocity in
tests/agents/policies/test_wrappers.py, command_to_goto in tests/agents/tools/test_command_to_goto.py.
"""

import math

import mujoco
import numpy as np
import pytest

import locogen_suite

_TOP = 3.0


def _env(seed=0, **kwargs):
  return locogen_suite.load('locogen_ant', 'joystick', task_kwargs=dict(kwargs, random=seed))


def _set_velocity(physics, velocity, quat=(1.0, 0.0, 0.0, 0.0)):
  physics.data.qpos[2] = 0.75
  physics.data.qpos[3:7] = quat
  physics.data.qvel[:] = 0.0
  physics.data.qvel[:2] = velocity
  mujoco.mj_forward(physics.model.ptr, physics.data.ptr)


def _commands(env, steps, action=None):
  """The world commands of `steps` control steps (episodes restart as they end)."""
  env.reset()
  action = np.zeros(8) if action is None else action
  commands = []
  for _ in range(steps):
    if env.step(action).last():
      env.reset()
    commands.append(env.task.velocity_command)
  return np.array(commands)


def test_the_command_changes_several_times_an_episode_with_reversals_and_stands():
  env = _env(seed=1)
  commands = _commands(env, 4000)  # 200 s: ten 20 s episodes' worth.
  changes = np.flatnonzero(np.any(np.diff(commands, axis=0) != 0, axis=1))
  # A mean of 3 s between changes: about 67 in 200 s.
  assert 45 <= len(changes) <= 95
  speeds = np.linalg.norm(commands[changes + 1], axis=1)
  assert 0.05 <= np.mean(speeds == 0) <= 0.3  # Stand commands.
  assert 0.3 <= np.mean(np.isclose(speeds, _TOP)) <= 0.6  # Full speed.
  assert speeds.max() <= _TOP + 1e-9
  before, after = commands[changes], commands[changes + 1]
  moving = (np.linalg.norm(before, axis=1) > 2.5) & (np.linalg.norm(after, axis=1) > 2.5)
  cosine = np.sum(before * after, axis=1)[moving] / (
      np.linalg.norm(before[moving], axis=1) * np.linalg.norm(after[moving], axis=1))
  assert np.sum(cosine < -0.7) >= 3  # Reversals at (nearly) full speed.


def test_the_command_observation_is_the_velocity_over_top_speed_in_the_yaw_frame():
  env = _env()
  env.reset()
  env.task.set_command((0.0, 1.5))
  yaw = 0.6
  quat = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
  _set_velocity(env.physics, (0.0, 0.0), quat)
  expected = 0.5 * np.array([math.cos(math.pi / 2 - yaw), math.sin(math.pi / 2 - yaw)])
  np.testing.assert_allclose(env.task.get_observation(env.physics)['command'], expected,
                             atol=1e-12)


def test_tracking_earns_one_and_standing_never_meets_a_moving_command():
  env = _env()
  env.reset()
  for command in [(3.0, 0.0), (0.0, -1.0), (0.3, 0.4), (0.0, 0.0)]:
    env.task.set_command(command)
    _set_velocity(env.physics, command)
    assert env.task.get_reward(env.physics) == pytest.approx(1.0)
    if any(command):
      # The trap of a wide kernel: standing still must earn little of a moving command's reward.
      _set_velocity(env.physics, (0.0, 0.0))
      assert env.task.get_reward(env.physics) <= 0.2 + 0.8 * 0.1 + 1e-9, command
  # Nearer is better, and the right speed in the wrong direction is not rewarded.
  env.task.set_command((3.0, 0.0))
  rewards = []
  for vx in (0.0, 1.0, 2.0, 2.5, 2.9):
    _set_velocity(env.physics, (vx, 0.0))
    rewards.append(env.task.get_reward(env.physics))
  assert np.all(np.diff(rewards) > 0)
  _set_velocity(env.physics, (-3.0, 0.0))
  assert env.task.get_reward(env.physics) == pytest.approx(0.2, abs=1e-3)
  # A slow command is tracked, not outrun: faster than commanded earns less.
  env.task.set_command((1.0, 0.0))
  _set_velocity(env.physics, (1.5, 0.0))
  assert env.task.get_reward(env.physics) == pytest.approx(0.2 + 0.8 * 0.5)
  _set_velocity(env.physics, (1.0, 0.5))  # Drift costs too.
  assert 0.2 < env.task.get_reward(env.physics) < 0.8


def test_one_state_and_a_batch_of_it_get_the_same_reward_under_changing_commands():
  env = _env(seed=2)
  rng = np.random.default_rng(0)
  env.reset()
  physics = env.physics
  for _ in range(30):
    env.task.set_command(rng.uniform(-2.1, 2.1, 2))
    physics.data.qpos[3:] = rng.normal(size=physics.model.nq - 3)
    physics.data.qvel[:] = rng.normal(scale=2.0, size=physics.model.nv)
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
    qpos, qvel = physics.data.qpos[None].copy(), physics.data.qvel[None].copy()
    assert env.task.rollout_reward(qpos, qvel, None)[0] == pytest.approx(
        env.task.get_reward(physics), abs=1e-9)
    observation = env.task.rollout_observation(qpos, qvel)
    for key, value in env.task.get_observation(physics).items():
      np.testing.assert_allclose(observation[key][0], value, atol=1e-9, err_msg=key)


def test_fall_cost_is_the_reward_of_the_step_that_falls():
  env = _env(fall_cost=5.0)
  env.reset()
  env.task.set_command((1.0, 0.0))
  _set_velocity(env.physics, (1.0, 0.0), quat=(0.0, 1.0, 0.0, 0.0))  # Upside down.
  assert env.task.get_reward(env.physics) == -5.0
  qpos, qvel = env.physics.data.qpos[None], env.physics.data.qvel[None]
  assert env.task.rollout_reward(qpos, qvel, None)[0] == -5.0


def test_pushes_kick_the_torso_and_are_off_by_default():
  # Without pushes nothing more is drawn: the same commands as before pushes existed.
  np.testing.assert_array_equal(_commands(_env(seed=4), 300), _commands(_env(seed=4), 300))
  env = _env(seed=4, push_speed=1.0, push_interval=0.05)  # A push every step.
  env.reset()
  before = env.physics.data.qvel[:2].copy()
  env.task.before_step(np.zeros(8), env.physics)
  assert np.linalg.norm(env.physics.data.qvel[:2] - before) == pytest.approx(1.0)
  quiet = _env(seed=4)
  quiet.reset()
  before = quiet.physics.data.qvel[:2].copy()
  quiet.task.before_step(np.zeros(8), quiet.physics)
  np.testing.assert_array_equal(quiet.physics.data.qvel[:2], before)


@pytest.mark.parametrize('kwargs,message', [
    ({'top_speed': 0}, 'top_speed must be a positive number'),
    ({'change_interval': -1.0}, 'change_interval must be a positive number'),
    ({'change_interval': 'often'}, 'change_interval must be a positive number'),
    ({'push_speed': -0.5}, 'push_speed must be >= 0'),
    ({'push_speed': float('nan')}, 'push_speed must be finite'),
    ({'stand_probability': 1.5}, r'stand_probability must be a number in \[0, 1\]'),
    ({'stand_probability': 0.6, 'full_speed_probability': 0.6}, 'must be at most 1'),
    ({'fall_cost': -1.0}, 'fall_cost must be >= 0'),
    ({'still_margin': 0.0}, 'still_margin must be a positive speed'),
    ({'still_margin': float('inf')}, 'still_margin must be a positive speed'),
])
def test_bad_arguments_are_refused_by_name(kwargs, message):
  with pytest.raises(ValueError, match=message):
    _env(**kwargs)


def test_set_command_refuses_bad_velocities():
  env = _env()
  for velocity, message in [((4.0, 0.0), 'at most top_speed'), ((1.0,), r'\(vx, vy\)'),
                            ((float('inf'), 0.0), 'finite')]:
    with pytest.raises(ValueError, match=message):
      env.task.set_command(velocity)


def test_an_infinite_change_interval_keeps_the_first_command():
  commands = _commands(_env(seed=5, change_interval=float('inf'), time_limit=1000), 400)
  assert len(np.unique(commands, axis=0)) == 1


def _draws(task, count):
  """The speeds of `count` commands the task draws."""
  speeds = []
  for _ in range(count):
    task._draw_command()  # pylint: disable=protected-access
    speeds.append(np.linalg.norm(task.velocity_command))
  return np.array(speeds)


def test_a_curriculum_starts_on_its_first_stage_and_moves_on_by_stage():
  env = _env(seed=6, curriculum='warm_start')
  task = env.task
  assert task.stage == 0 and len(task.stages) == 3
  # Stage 0 is what a walker along a heading knows: every command at full speed.
  np.testing.assert_allclose(_draws(task, 300), _TOP)
  assert task.push_speed == 0
  task.set_stage(1)  # The task's own distribution: stands, lower speeds, full speed.
  speeds = _draws(task, 3000)
  assert abs(np.mean(speeds == 0) - 0.15) < 0.03  # 3000 draws: std 0.0065.
  assert abs(np.mean(np.isclose(speeds, _TOP)) - 0.45) < 0.04
  between = speeds[(speeds > 0) & ~np.isclose(speeds, _TOP)]
  assert abs(np.mean(between) - _TOP / 2) < 0.15  # Uniform in [0, top]: std 0.035.
  task.set_stage(2)
  assert task.push_speed == 1.0
  task.set_stage(0)
  assert task.push_speed == 0


def test_a_stage_sets_over_the_arguments_the_task_was_built_with():
  env = _env(stand_probability=0.5, full_speed_probability=0.0,
             curriculum=((0, {'stand_probability': 0.0}), (10, {})))
  assert np.all(_draws(env.task, 200) > 0)
  env.task.set_stage(1)
  assert abs(np.mean(_draws(env.task, 2000) == 0) - 0.5) < 0.05


def test_the_stage_of_a_step_count_is_the_last_one_started():
  stages = ((0, {}), (100, {}), (250, {}))
  got = [locogen_suite.locogen_ant.curriculum_stage(stages, s) for s in (0, 99, 100, 249, 250, 10**9)]
  assert got == [0, 0, 1, 1, 2, 2]
  assert locogen_suite.locogen_ant.curriculum_stage(None, 5000) == 0
  starts = [start for start, _ in locogen_suite.locogen_ant.CURRICULA['warm_start']]
  assert locogen_suite.locogen_ant.curriculum_stage('warm_start', starts[-1] - 1) == 1


@pytest.mark.parametrize('curriculum,message', [
    ('gentle', "Unknown curriculum 'gentle'"),
    (((5, {}),), 'the first at 0'),
    (((0, {}), (0, {})), 'rising'),
    (((0, {}), (10.5, {})), 'whole step counts'),
    (((0, {'top_speed': 2.0}),), r"sets \['top_speed'\]"),
    (((0, {}), (10, {'push_speed': -1.0})), 'stage 1: push_speed must be >= 0'),
    (3, 'curriculum must be a name or'),
])
def test_bad_curricula_are_refused_when_the_task_is_built(curriculum, message):
  with pytest.raises(ValueError, match=message):
    _env(curriculum=curriculum)


def test_set_stage_refuses_stages_it_does_not_have():
  with pytest.raises(ValueError, match='no curriculum'):
    _env().task.set_stage(1)
  with pytest.raises(ValueError, match=r'stage must be in \[0, 3\)'):
    _env(curriculum='warm_start').task.set_stage(3)


def test_push_directions_fill_the_circle_at_the_mean_interval():
  task = _env(seed=7, push_speed=0.8, push_interval=0.5).task
  kicks = [task.draw_push() for _ in range(20000)]
  drawn = np.array([k for k in kicks if k is not None])
  # A kick every 0.5 s is one in 10 control steps: 2000 +- 42 of 20000.
  assert abs(len(drawn) - 2000) < 200
  np.testing.assert_allclose(np.linalg.norm(drawn, axis=1), 0.8)
  angles = np.arctan2(drawn[:, 1], drawn[:, 0])
  counts, _ = np.histogram(angles, bins=8, range=(-np.pi, np.pi))
  assert counts.min() > 0.7 * len(drawn) / 8  # Every octant, about evenly (std 5 % each).
  assert abs(np.mean(np.cos(angles))) < 0.07 and abs(np.mean(np.sin(angles))) < 0.07


@pytest.mark.parametrize('margin', [0.3, 0.1])
def test_a_stand_commands_track_term_is_a_tenth_at_the_still_margin(margin):
  env = _env(still_margin=margin)
  env.reset()
  env.task.set_command((0.0, 0.0))
  for speed, track in ((0.0, 1.0), (margin, 0.1)):
    _set_velocity(env.physics, (0.0, speed))
    assert env.task.get_reward(env.physics) == pytest.approx(0.2 + 0.8 * track)
    qpos, qvel = env.physics.data.qpos[None], env.physics.data.qvel[None]
    assert env.task.rollout_reward(qpos, qvel, None)[0] == pytest.approx(0.2 + 0.8 * track)
