"""The episodes every controller is compared on, each protocol a small declarative description.

Every method runs the same seeded episodes. A protocol names the goto task arguments of its
episodes and, where the goal moves, how: `directions` spreads the episodes over goals
`goal_distance` metres away along those world directions; `jumps` moves the goal at those times
(s) to a new point 1-8 m from the ant; `carrot` keeps the goal `goal_distance` metres ahead of the
ant along its direction, so that the controller walks a heading. `turns` turn the carrot at
`change_at` seconds by each of those angles; `stop` instead puts the goal where the ant is then,
and leaves it there, so that the controller must stop from full speed and stand. `push_speed`
kicks the torso every `push_every` seconds by a horizontal velocity of that size, in a direction
drawn from the episode's own seed. `task` is the goto task the episodes run: the terrain rows
(`TERRAIN_ROWS`, run on request: `compare.py --rows=terrain`) put goto on ground that no
controller was trained on.
"""

import dataclasses
import math

import mujoco
import numpy as np

from locogen_suite import locogen_ant

HEADINGS = tuple(np.radians(np.arange(0, 360, 15)))
COMPASS = tuple(np.radians(np.arange(0, 360, 45)))
TURNS = tuple(np.radians([90, -90, 135, -135, 180, -180]))  # Either way: the gait is not even.
_JUMP_DISTANCE = (1.0, 8.0)  # Metres from the ant to the goal after a jump.


@dataclasses.dataclass(frozen=True)
class Protocol:
  name: str
  description: str
  task_kwargs: tuple = ()  # (name, value) pairs for the goto task.
  directions: tuple = ()  # World directions (radians) of fixed goals or of the carrot.
  goal_distance: float = 5.0  # Metres, with `directions`.
  jumps: tuple = ()  # Times (s) at which the goal jumps.
  carrot: bool = False
  change_at: float = None  # Seconds: when the carrot turns by each of `turns`, or stops.
  turns: tuple = ()  # Angles (radians) the carrot's direction turns by at `change_at`.
  stop: bool = False  # At `change_at`, the goal moves to the ant and stays.
  push_speed: float = 0.0  # m/s: the size of each kick (0: none).
  push_every: float = 2.0  # Seconds between kicks.
  task: str = 'goto'  # The goto task of the episodes: goto, or one on other ground.

  @property
  def goto_rows(self):
    """Whether the row counts in the goto rows' fall rate: goals to reach, on the plain task.
    A carrot is never reached, so success does not apply; kicks and terrain are rows of their
    own."""
    return not self.carrot and not self.push_speed and self.task == 'goto'


PROTOCOLS = (
    Protocol('train', 'goto as trained: goals 1-8 m away in any direction, 15 s.'),
    Protocol('far', 'goals 8-12 m away, 20 s (held out: farther than any training goal).',
             task_kwargs=(('goal_distance', (8.0, 12.0)), ('time_limit', 20.0))),
    Protocol('compass', 'goals 5 m away at the 8 compass and diagonal directions, 15 s.',
             directions=COMPASS),
    Protocol('moving', 'the goal jumps twice, at 10 s and 20 s, to a new point 1-8 m from the '
             'ant; 30 s. Success is being within the radius of the last goal at the end.',
             task_kwargs=(('time_limit', 30.0),), jumps=(10.0, 20.0)),
    Protocol('headings', 'walk along each of 24 headings (every 15 degrees) for 10 s, driven by a '
             'goal kept 5 m ahead of the ant along the heading.',
             task_kwargs=(('time_limit', 10.0),), directions=HEADINGS, carrot=True),
    Protocol('turn', 'walk 3 s along each of 24 headings (a carrot, as in headings), then the '
             'heading turns by 90, 135 or 180 degrees either way for 3 s more.',
             task_kwargs=(('time_limit', 6.0),), directions=HEADINGS, carrot=True,
             change_at=3.0, turns=TURNS),
    Protocol('stand', 'walk 3 s along each of 24 headings (a carrot), then the goal is put '
             'where the ant is and stays there for 4 s: stop and stand.',
             task_kwargs=(('time_limit', 7.0),), directions=HEADINGS, carrot=True,
             change_at=3.0, stop=True),
    Protocol('push', 'goto as trained (goals 1-8 m away, 15 s), with a kick of 1 m/s in a '
             'random horizontal direction every 2 s.', push_speed=1.0, push_every=2.0),
)
# Ground the controllers never saw (locogen_suite/terrain.py), at the two named roughness levels
# (locogen_ant.ROUGHNESS) and with boxes across the way.
TERRAIN_PROTOCOLS = (
    Protocol('rough_gentle', 'goto as trained, on rough ground at the gentle level '
             '(locogen_ant.ROUGHNESS).', task='goto_rough',
             task_kwargs=(('roughness', locogen_ant.ROUGHNESS['gentle']),)),
    Protocol('rough_hard', 'goto as trained, on rough ground at the hard level.',
             task='goto_rough', task_kwargs=(('roughness', locogen_ant.ROUGHNESS['hard']),)),
    Protocol('obstacles', 'goals 4-8 m away, 15 s, with three boxes 0.8 m tall drawn around the '
             'way, the first across the straight line (goto_obstacles).', task='goto_obstacles'),
)
BY_NAME = {protocol.name: protocol for protocol in PROTOCOLS + TERRAIN_PROTOCOLS}
ROWS = tuple(protocol.name for protocol in PROTOCOLS)  # compare.py's default rows.
TERRAIN_ROWS = tuple(protocol.name for protocol in TERRAIN_PROTOCOLS)
ALL_ROWS = ROWS + TERRAIN_ROWS
# Names that --rows expands to a group of rows.
GROUPS = {'default': ROWS, 'terrain': TERRAIN_ROWS, 'all': ALL_ROWS}


def get(name):
  """The protocol of row `name`; a `Protocol` passes through."""
  if isinstance(name, Protocol):
    return name
  if name not in BY_NAME:
    raise ValueError(f'Unknown row {name!r}; rows: {list(ALL_ROWS)}.')
  return BY_NAME[name]


def expand(names):
  """Row names, with each of GROUPS' names replaced by its rows (in order, each row once)."""
  rows = []
  for name in names:
    for row in GROUPS.get(name, (name,)):
      if row not in rows:
        rows.append(row)
  return tuple(rows)


def _unit(angle):
  return np.array([math.cos(angle), math.sin(angle)])


def _jumps(times, control_timestep, seed):
  """Moves the goal at each of `times` to a new point near the ant. Every episode draws from its
  own seed (a list, apart from the tasks' integer seeds), so the jumps are the same for every
  method even when one falls early."""
  steps = [int(round(t / control_timestep)) for t in times]
  random = np.random.RandomState(seed)
  offsets = []
  for _ in steps:
    angle = random.uniform(-np.pi, np.pi)
    offsets.append(random.uniform(*_JUMP_DISTANCE) * _unit(angle))

  def jump(env, step):
    if step in steps:
      env.physics.set_goal_position(env.physics.torso_position()[:2] + offsets[steps.index(step)])
  return jump


def _pushes(speed, every, control_timestep, seed):
  """Kicks the torso by `speed` m/s every `every` seconds (first at `every`), in directions
  drawn from the episode's own seed: the same kicks for every method."""
  period = int(round(every / control_timestep))
  random = np.random.RandomState(seed)
  angles = {}

  def kick(env, step):
    if step and step % period == 0:
      if step not in angles:
        angles[step] = random.uniform(-np.pi, np.pi)
      physics = env.physics
      physics.data.qvel[:2] += speed * _unit(angles[step])
      # The velocity stage (sensors, the step's first mj_step2) then sees the kicked velocity.
      mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
  return kick


def _carrot(heading, distance, change_step=None, turn=0.0, stop=False):
  """Keeps the goal `distance` ahead along `heading`; from `change_step` on, along
  `heading + turn`, or (with `stop`) fixed where the ant was at that step."""
  before, after = distance * _unit(heading), distance * _unit(heading + turn)

  def before_step(env, step):
    if change_step is None or step < change_step:
      env.physics.set_goal_position(env.physics.torso_position()[:2] + before)
    elif not stop:
      env.physics.set_goal_position(env.physics.torso_position()[:2] + after)
    elif step == change_step:
      env.physics.set_goal_position(env.physics.torso_position()[:2])
  return before_step


def episodes_of(name, episodes, seed, control_timestep):
  """[(task kwargs, before_step or None, label)] for protocol `name`, the same for every method.

  With directions, each direction gets ceil(episodes / len(directions)) episodes and is their
  label.
  """
  protocol = get(name)
  kwargs = dict(protocol.task_kwargs)
  if protocol.change_at is not None:
    change_step = int(round(protocol.change_at / control_timestep))
    turns = protocol.turns or (0.0,)
    pairs = [(a, t) for a in protocol.directions for t in turns]
    per = math.ceil(episodes / len(pairs))
    return [(dict(kwargs, goal=tuple(float(x) for x in protocol.goal_distance * _unit(a))),
             _carrot(a, protocol.goal_distance, change_step, t, protocol.stop),
             (float(a), float(t)) if protocol.turns else float(a))
            for a, t in pairs for _ in range(per)]
  if protocol.directions:
    per = math.ceil(episodes / len(protocol.directions))
    return [(dict(kwargs, goal=tuple(float(x) for x in protocol.goal_distance * _unit(a))),
             _carrot(a, protocol.goal_distance) if protocol.carrot else None, float(a))
            for a in protocol.directions for _ in range(per)]
  if protocol.jumps:
    return [(kwargs, _jumps(protocol.jumps, control_timestep, [seed, i, 1]), None)
            for i in range(episodes)]
  if protocol.push_speed:
    return [(kwargs, _pushes(protocol.push_speed, protocol.push_every, control_timestep,
                             [seed, i, 2]), None)
            for i in range(episodes)]
  return [(kwargs, None, None)] * episodes


def speed_along(path, direction, control_timestep, window):
  """[T + 1 - window] speeds (m/s) along world `direction` (radians), each the torso's
  displacement over `window` steps: the gait's sway within a stride averages out."""
  path = np.asarray(path)
  displacement = (path[window:] - path[:-window]) @ _unit(direction)
  return displacement / (window * control_timestep)


def change_metrics(path, protocol, label, control_timestep):
  """What a turn or stop episode measures after the change at `protocol.change_at`.

  turn: speed_before (m/s along the old heading over the second before the change), and
  recovery_time (s from the change until the speed along the new heading, over 0.5 s windows,
  first reaches 90 % of speed_before; None if it never does).
  stop: stop_time (s from the change until the horizontal speed, over 0.25 s windows, stays at
  or below 0.05 m/s to the end; None if it never does) and final_speed (m/s, the last second).
  """
  path = np.asarray(path)
  change = int(round(protocol.change_at / control_timestep))
  second = int(round(1 / control_timestep))
  if len(path) <= change + 1:  # It fell before the change.
    return ({'speed_before': None, 'recovery_time': None} if protocol.turns else
            {'stop_time': None, 'final_speed': None})
  if protocol.turns:
    heading, turn = label
    before = float(np.dot(path[change] - path[change - second], _unit(heading)))
    window = second // 2
    after = speed_along(path[change:], heading + turn, control_timestep, window)
    reached = np.flatnonzero(after >= 0.9 * before) if before > 0 else np.array([])
    # A window ending at step k + window: the speed is reached by then.
    recovery = float((reached[0] + window) * control_timestep) if reached.size else None
    return {'speed_before': before, 'recovery_time': recovery}
  window = second // 4
  speeds = np.linalg.norm(path[change + window:] - path[change:-window], axis=1) / (
      window * control_timestep)
  moving = np.flatnonzero(speeds > 0.05)
  if not moving.size:
    stop_time = 0.0
  elif moving[-1] + 1 < len(speeds):  # Still from the window after the last moving one.
    stop_time = float((moving[-1] + 1 + window) * control_timestep)
  else:
    stop_time = None
  return {'stop_time': stop_time, 'final_speed': float(np.linalg.norm(path[-1] - path[-1 - second]))}


def heading_error(path, heading):
  """Angle (radians) between the mean velocity (start to end of `path`) and `heading`."""
  dx, dy = np.asarray(path[-1]) - np.asarray(path[0])
  return abs((math.atan2(dy, dx) - heading + math.pi) % (2 * math.pi) - math.pi)
