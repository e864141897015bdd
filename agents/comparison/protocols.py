"""The episodes every controller is compared on, each protocol a small declarative description.

Every method runs the same seeded episodes. A protocol names the goto task arguments of its
episodes and, where the goal moves, how: `directions` spreads the episodes over goals
`goal_distance` metres away along those world directions; `jumps` moves the goal at those times
(s) to a new point 1-8 m from the ant; `carrot` keeps the goal `goal_distance` metres ahead of the
ant along its direction, so that the controller walks a heading.
"""

import dataclasses
import math

import numpy as np

HEADINGS = tuple(np.radians(np.arange(0, 360, 15)))
COMPASS = tuple(np.radians(np.arange(0, 360, 45)))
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

  @property
  def goto_rows(self):
    return not self.carrot  # A carrot is never reached: success does not apply.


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
)
BY_NAME = {protocol.name: protocol for protocol in PROTOCOLS}
ROWS = tuple(BY_NAME)


def get(name):
  if name not in BY_NAME:
    raise ValueError(f'Unknown row {name!r}; rows: {list(ROWS)}.')
  return BY_NAME[name]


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


def _carrot(heading, distance):
  direction = distance * _unit(heading)

  def before_step(env, unused_step):
    env.physics.set_goal_position(env.physics.torso_position()[:2] + direction)
  return before_step


def episodes_of(name, episodes, seed, control_timestep):
  """[(task kwargs, before_step or None, label)] for protocol `name`, the same for every method.

  With directions, each direction gets ceil(episodes / len(directions)) episodes and is their
  label.
  """
  protocol = get(name)
  kwargs = dict(protocol.task_kwargs)
  if protocol.directions:
    per = math.ceil(episodes / len(protocol.directions))
    return [(dict(kwargs, goal=tuple(float(x) for x in protocol.goal_distance * _unit(a))),
             _carrot(a, protocol.goal_distance) if protocol.carrot else None, float(a))
            for a in protocol.directions for _ in range(per)]
  if protocol.jumps:
    return [(kwargs, _jumps(protocol.jumps, control_timestep, [seed, i, 1]), None)
            for i in range(episodes)]
  return [(kwargs, None, None)] * episodes


def heading_error(path, heading):
  """Angle (radians) between the mean velocity (start to end of `path`) and `heading`."""
  dx, dy = np.asarray(path[-1]) - np.asarray(path[0])
  return abs((math.atan2(dy, dx) - heading + math.pi) % (2 * math.pi) - math.pi)
