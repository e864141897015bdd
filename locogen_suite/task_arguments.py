"""The Locogen Ant tasks' arguments (locogen_ant.py): their checks, and the joystick's curricula.

Every check raises ValueError naming the argument, before a task is built, so that a wrong
argument fails where it is given rather than as NaN rewards or episodes that never end.
"""

import math

import numpy as np

# Named command curricula of the joystick task (its `curriculum` argument): stages of (the run's
# control step it starts at, the task's arguments from then on, over the ones it was built with).
# A training run moves its environments on (`Joystick.set_stage`) as its step count passes each
# start. 'warm_start' begins with what a walker along a heading knows (full-speed commands whose
# heading changes), then adds stands, lower speeds and reversals (the task's own distribution),
# then, in the last third of a 30M-step run, kicks of 1 m/s every 2 s (compare's push row).
CURRICULA = {
    'warm_start': ((0, dict(stand_probability=0.0, full_speed_probability=1.0)),
                   (2_000_000, {}),
                   (20_000_000, dict(push_speed=1.0, push_interval=2.0))),
    # warm_start's last stage from the first step: for a run that continues a command network.
    'pushes': ((0, dict(push_speed=1.0, push_interval=2.0)),),
}
# The arguments a curriculum stage may set.
STAGE_ARGUMENTS = ('change_interval', 'stand_probability', 'full_speed_probability',
                   'push_speed', 'push_interval')


def check_finite(name, value):
  # A string or a complex number would otherwise fail inside numpy, naming nothing.
  if np.asarray(value).dtype.kind not in 'iuf':
    raise ValueError(f'{name} must be a real number or numbers, got {value!r}.')
  if not np.all(np.isfinite(value)):
    raise ValueError(f'{name} must be finite, got {value!r}.')


def _is_number(value):
  return np.ndim(value) == 0 and np.asarray(value).dtype.kind in 'iuf'


def checked_action(action, size):
  """The action (`size` real, finite numbers) as a list of floats."""
  action = np.asarray(action)
  if action.dtype.kind not in 'biuf':  # float64 conversion would drop an imaginary part.
    raise ValueError(f'Action must be real numbers, got dtype {action.dtype}: {action!r}.')
  if action.shape != (size,):
    raise ValueError(f'Action must have shape ({size},), got {action.shape}.')
  values = action.tolist()
  if not all(map(math.isfinite, values)):  # 5x faster than numpy for 8 numbers.
    raise ValueError(f'Action contains NaN or inf: {action!r}.')
  return values


def check_time_limit(time_limit):
  # NaN would never end an episode, and 0 or less would end it after one step.
  if not _is_number(time_limit):
    raise ValueError(f'time_limit must be a number of seconds (inf: no limit), got '
                     f'{time_limit!r}.')
  if not time_limit > 0:
    raise ValueError(f'time_limit must be positive (inf: no limit), got {time_limit!r}.')


def check_fall_cost(fall_cost):
  check_finite('fall_cost', fall_cost)
  if np.ndim(fall_cost) != 0 or fall_cost < 0:
    raise ValueError(f'fall_cost must be >= 0, got {fall_cost!r}.')


def check_probability(name, value):
  check_finite(name, value)
  if np.ndim(value) != 0 or not 0 <= value <= 1:
    raise ValueError(f'{name} must be a number in [0, 1], got {value!r}.')


def check_walk(heading, target_speed, start_probability, fall_cost, change_interval,
               drift_margin):
  """Checks the arguments of `locogen_ant.Walk`."""
  if not _is_number(change_interval) or not change_interval > 0:
    raise ValueError(f'change_interval must be a positive number of seconds (inf: no '
                     f'changes), got {change_interval!r}.')
  if heading is not None and math.isfinite(change_interval):
    raise ValueError('change_interval is for the walk task, whose heading is drawn: a task '
                     f'with the fixed heading {heading!r} keeps it.')
  check_finite('drift_margin', drift_margin)
  if np.ndim(drift_margin) != 0 or not drift_margin > 0:
    raise ValueError(f'drift_margin must be a positive speed in m/s, got {drift_margin!r}.')
  check_fall_cost(fall_cost)
  check_probability('start_probability', start_probability)
  if heading is not None:
    check_finite('heading', heading)
  check_finite('target_speed', target_speed)
  if target_speed <= 0:
    raise ValueError(f'target_speed must be positive, got {target_speed!r}.')


def check_goto(goal, goal_distance, goal_radius):
  """Checks the arguments of `locogen_ant.Goto`; returns the goal as float64 (x, y) or None."""
  if goal is not None:
    check_finite('goal', goal)
    goal = np.asarray(goal, dtype=np.float64)
    if goal.shape != (2,):
      raise ValueError(f'goal must be (x, y), got shape {goal.shape}.')
  check_finite('goal_distance', goal_distance)
  if np.shape(goal_distance) != (2,):
    raise ValueError(f'goal_distance must be (min, max), got {goal_distance!r}.')
  low, high = goal_distance
  if not 0 <= low <= high:
    raise ValueError(f'goal_distance must satisfy 0 <= min <= max, got {goal_distance!r}.')
  check_finite('goal_radius', goal_radius)
  if goal_radius <= 0:
    raise ValueError(f'goal_radius must be positive, got {goal_radius!r}.')
  return goal


def check_joystick(top_speed, fall_cost, still_margin):
  """Checks the arguments of `locogen_ant.Joystick` that no curriculum stage sets."""
  if not _is_number(top_speed) or not top_speed > 0:
    raise ValueError(f'top_speed must be a positive number, got {top_speed!r}.')
  check_fall_cost(fall_cost)
  if not _is_number(still_margin) or not 0 < still_margin < float('inf'):
    raise ValueError(f'still_margin must be a positive speed, got {still_margin!r}.')


def check_commands(change_interval, stand_probability, full_speed_probability, push_speed,
                   push_interval):
  """Checks the joystick's command distribution and pushes (what a curriculum stage sets)."""
  for name, value in (('change_interval', change_interval), ('push_interval', push_interval)):
    if not _is_number(value) or not value > 0:
      raise ValueError(f'{name} must be a positive number, got {value!r}.')
  check_finite('push_speed', push_speed)
  if np.ndim(push_speed) != 0 or push_speed < 0:
    raise ValueError(f'push_speed must be >= 0, got {push_speed!r}.')
  check_probability('stand_probability', stand_probability)
  check_probability('full_speed_probability', full_speed_probability)
  if stand_probability + full_speed_probability > 1:
    raise ValueError(f'stand_probability + full_speed_probability must be at most 1, got '
                     f'{stand_probability!r} + {full_speed_probability!r}.')


def check_velocity(velocity, top_speed):
  """Checks a joystick command; returns it as a float64 (vx, vy) array and its speed."""
  check_finite('velocity', velocity)
  velocity = np.array(velocity, np.float64)
  if velocity.shape != (2,):
    raise ValueError(f'velocity must be (vx, vy), got shape {velocity.shape}.')
  speed = math.hypot(*velocity)
  if speed > top_speed * (1 + 1e-9):
    raise ValueError(f'velocity must be at most top_speed={top_speed:g} m/s in size, '
                     f'got {speed:g}.')
  return velocity, speed


def curriculum_stages(curriculum):
  """The stages of a joystick `curriculum` (None, a name of CURRICULA, or stages), checked."""
  if curriculum is None:
    return ()
  if isinstance(curriculum, str):
    if curriculum not in CURRICULA:
      raise ValueError(f'Unknown curriculum {curriculum!r}; the CURRICULA ones: {sorted(CURRICULA)}.')
    curriculum = CURRICULA[curriculum]
  try:
    stages = tuple((start, dict(arguments)) for start, arguments in curriculum)
  except (TypeError, ValueError):
    raise ValueError(f'curriculum must be a name or (start step, arguments) pairs, got '
                     f'{curriculum!r}.') from None
  starts = [start for start, _ in stages]
  if (not stages or not all(isinstance(x, (int, np.integer)) for x in starts) or starts[0] != 0
      or any(b <= a for a, b in zip(starts, starts[1:]))):
    raise ValueError(f'A curriculum\'s stages start at rising whole step counts, the first at 0; '
                     f'got {starts}.')
  for start, arguments in stages:
    unknown = sorted(set(arguments) - set(STAGE_ARGUMENTS))
    if unknown:
      raise ValueError(f'The curriculum stage at step {start} sets {unknown}; a stage sets only '
                       f'{list(STAGE_ARGUMENTS)}.')
  return tuple((int(start), arguments) for start, arguments in stages)


def curriculum_stage(curriculum, steps):
  """The index of the stage of `curriculum` (as the joystick takes it) that a run is on after
  `steps` control steps: the last one that has started; 0 without a curriculum."""
  stages = curriculum_stages(curriculum)
  return max([i for i, (start, _) in enumerate(stages) if start <= steps], default=0)
