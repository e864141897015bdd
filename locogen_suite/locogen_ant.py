"""Locogen Ant domain: a gym-style Ant that walks along any heading or to a goal.

Tasks:
  walk_pos_x, walk_neg_x, walk_pos_y, walk_neg_y: walk along a fixed world direction.
  walk: walk along a heading given as an argument, or drawn per episode.
  goto: walk to a goal point on the plane and stop there.
  joystick: follow a commanded velocity that changes at random times, standing still included.

Every task shares the same proprioceptive observations, so a primitive trained on one task runs
unchanged inside another, and adds a two-element egocentric `command`: the unit vector of the
commanded heading (walk tasks), the vector to the goal (goto) or the commanded velocity as a share
of the top speed (joystick), all in the torso's yaw frame. A unit heading is a full-speed velocity
command, so a joystick policy walks the walk tasks unchanged.
"""

import math

from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
import mujoco as mj
import numpy as np

from locogen_suite import ant_model
from locogen_suite import ant_task
from locogen_suite import rewards
from locogen_suite import start_states as start_state_pools
from locogen_suite import task_arguments as arguments
from locogen_suite import terrain as terrain_lib
from locogen_suite.frames import rollout_upright

_CONTROL_TIMESTEP = 0.05  # As in the original study; the model's timestep is 0.01 s.
_WALK_TIME_LIMIT = 10
_GOTO_TIME_LIMIT = 15  # The farthest default goal (8 m) takes 8 s at 1 m/s.

# Walking: the move reward grows linearly with speed along the heading up to this.
_WALK_SPEED = 3.0
# Sideways speed at which the drift factor has fallen to 0.1.
_DRIFT_MARGIN = 1.0

# Goto: goals are drawn at a uniform angle and a distance uniform in this range (m).
_GOAL_DISTANCE = (1.0, 8.0)
GOAL_RADIUS = 0.5  # Success: torso-to-goal horizontal distance at the end of the episode.
_APPROACH_SPEED = 1.5  # Speed towards the goal at which the approach term is 1.
_PROXIMITY_MARGIN = 10.0  # Distance beyond the radius at which the proximity term reaches 0.
_STILL_SPEED = 0.1  # Horizontal speeds below this count as standing still.

# Joystick: long enough for several command changes an episode at the mean interval (s).
_JOYSTICK_TIME_LIMIT = 20
_CHANGE_INTERVAL = 3.0
_STAND_PROBABILITY = 0.15  # Shares of the drawn commands that stand, and that go at top speed.
_FULL_SPEED_PROBABILITY = 0.45
_PUSH_INTERVAL = 5.0  # Mean seconds between pushes, where pushes are on.
# The drift margin of a command slower than _DRIFT_MARGIN is its speed, down to this; a standing
# command's speed margin is this too (m/s).
_MIN_MARGIN = 0.3

# The rough tasks' two named levels (m, lowest to highest point), named by a rule, not by choice:
# 'gentle' is the largest roughness at which walk_takeover, through GoalVelocity, still reaches
# 90 % of goto's goals zero-shot, and 'hard' the smallest at which it reaches fewer than 50 %
# (docs/results.md, "Rough ground and obstacles": the sweep that measured them).
ROUGHNESS = {'gentle': 0.2, 'hard': 0.45}
_OBSTACLES = 3
_OBSTACLE_GOAL_DISTANCE = (4.0, 8.0)

_UPRIGHT_DEVIATION = 30  # Degrees of tilt that still earn the full upright reward.
_UPRIGHT_COS = math.cos(math.radians(_UPRIGHT_DEVIATION))


# Walk episodes given a pool of start states (see `Walk`) start from one with this probability,
# so that half of them still start from rest, as the primitives were trained.
_START_PROBABILITY = 0.5
# A heading change turns a quarter either way or reverses, so the heading stays on one of the four
# primitives' axes when it starts on one, and every change is a takeover of one by another.
_TURNS = (np.pi / 2, np.pi, -np.pi / 2)

# The fixed-heading walk tasks and the world heading (radians) each walks along.
HEADINGS = {'walk_pos_x': 0.0, 'walk_neg_x': np.pi, 'walk_pos_y': np.pi / 2,
            'walk_neg_y': -np.pi / 2}


SUITE = containers.TaggedTasks()

# The model and its Physics, as dm_control's suite domains give theirs (xml/locogen_ant.xml is the
# model written out), and the joystick's named command curricula.
get_model_and_assets = ant_model.get_model_and_assets
model_assets = ant_model.model_assets
Physics = ant_model.Physics
CURRICULA = arguments.CURRICULA
curriculum_stage = arguments.curriculum_stage
_NUM_JOINTS, _FREEJOINT_QPOS, _FREEJOINT_QVEL = (
    ant_model.NUM_JOINTS, ant_model.FREEJOINT_QPOS, ant_model.FREEJOINT_QVEL)
_FALLEN_UPRIGHT = ant_model.FALLEN_UPRIGHT


def _environment(task, goal, time_limit, environment_kwargs, terrain=terrain_lib.FLAT):
  arguments.check_time_limit(time_limit)
  task.set_terrain(terrain)
  xml, assets = get_model_and_assets(goal=goal, terrain=terrain)
  # Each environment gets its own copy of a model compiled once per process: a batch of 256
  # environments is made in a fraction of a second instead of 40 compilations' worth.
  physics = Physics.from_model(ant_model.compiled(xml, tuple(sorted(assets.items()))).copy())
  return control.Environment(physics, task, time_limit=time_limit,
                             control_timestep=_CONTROL_TIMESTEP,
                             **(environment_kwargs or {}))


@SUITE.add('benchmarking')
def walk(heading=None, target_speed=_WALK_SPEED, time_limit=_WALK_TIME_LIMIT, random=None,
         environment_kwargs=None, start_states=None, start_probability=_START_PROBABILITY,
         fall_cost=0.0, change_interval=float('inf'), drift_margin=_DRIFT_MARGIN,
         roughness=0.0, height_scan=False, min_roughness=None):
  """Returns the Walk task: walk along `heading` (radians), drawn per episode if None.

  With `start_states` (a pool of recorded states: see `Walk`), each episode starts from one of
  them with `start_probability`. `fall_cost` is the reward's penalty for the step that falls.
  With a finite `change_interval` (drawn headings only) the heading turns mid-episode.
  `drift_margin` is the sideways speed at which the straight term has fallen to 0.1; a
  smaller one pulls harder towards walking straight. `roughness` (m), `height_scan` and
  `min_roughness` (each episode's roughness uniform from it to `roughness`) give the ground (see
  `terrain`). The four fixed-heading tasks take the same arguments.
  """
  ground = terrain_lib.Terrain(roughness=roughness, height_scan=height_scan,
                               min_roughness=min_roughness)
  task = Walk(heading=heading, target_speed=target_speed, random=random,
              start_states=start_states, start_probability=start_probability,
              fall_cost=fall_cost, change_interval=change_interval,
              drift_margin=drift_margin)
  return _environment(task, False, time_limit, environment_kwargs, ground)


@SUITE.add('benchmarking')
def walk_pos_x(**kwargs):
  """Returns the Walk task along world +x."""
  return walk(heading=HEADINGS['walk_pos_x'], **kwargs)


@SUITE.add('benchmarking')
def walk_neg_x(**kwargs):
  """Returns the Walk task along world -x."""
  return walk(heading=HEADINGS['walk_neg_x'], **kwargs)


@SUITE.add('benchmarking')
def walk_pos_y(**kwargs):
  """Returns the Walk task along world +y."""
  return walk(heading=HEADINGS['walk_pos_y'], **kwargs)


@SUITE.add('benchmarking')
def walk_neg_y(**kwargs):
  """Returns the Walk task along world -y."""
  return walk(heading=HEADINGS['walk_neg_y'], **kwargs)


@SUITE.add('benchmarking')
def joystick(top_speed=_WALK_SPEED, change_interval=_CHANGE_INTERVAL,
             stand_probability=_STAND_PROBABILITY, full_speed_probability=_FULL_SPEED_PROBABILITY,
             push_speed=0.0, push_interval=_PUSH_INTERVAL, fall_cost=0.0,
             time_limit=_JOYSTICK_TIME_LIMIT, random=None, environment_kwargs=None,
             curriculum=None, still_margin=_MIN_MARGIN, roughness=0.0, height_scan=False,
             min_roughness=None):
  """Returns the Joystick task: track a velocity command that changes at random times.

  Pushes (`push_speed` m/s kicks, about 0.5 for a firm shove) are off by default. `curriculum`
  (a name of `CURRICULA`, or its stages) trains on its first stage until a run moves it on.
  `roughness` (m), `height_scan` and `min_roughness` give the ground (see `terrain`).
  """
  ground = terrain_lib.Terrain(roughness=roughness, height_scan=height_scan,
                               min_roughness=min_roughness)
  task = Joystick(top_speed=top_speed, change_interval=change_interval,
                  stand_probability=stand_probability,
                  full_speed_probability=full_speed_probability, push_speed=push_speed,
                  push_interval=push_interval, fall_cost=fall_cost, random=random,
                  curriculum=curriculum, still_margin=still_margin)
  return _environment(task, False, time_limit, environment_kwargs, ground)


@SUITE.add('benchmarking')
def goto(goal=None, goal_distance=_GOAL_DISTANCE, goal_radius=GOAL_RADIUS,
         time_limit=_GOTO_TIME_LIMIT, random=None, environment_kwargs=None, roughness=0.0,
         obstacles=0, height_scan=False, min_roughness=None):
  """Returns the Goto task: reach `goal=(x, y)`, drawn per episode if None, and stop there.

  `roughness` (m), `obstacles` (boxes between the start and the goal), `height_scan` and
  `min_roughness` (each episode's roughness uniform from it to `roughness`) give the ground (see
  `terrain`).
  """
  ground = terrain_lib.Terrain(roughness=roughness, obstacles=obstacles, height_scan=height_scan,
                               min_roughness=min_roughness)
  task = Goto(goal=goal, goal_distance=goal_distance, goal_radius=goal_radius, random=random)
  return _environment(task, True, time_limit, environment_kwargs, ground)


@SUITE.add('benchmarking', 'hard')
def walk_rough(roughness=ROUGHNESS['hard'], **kwargs):
  """Returns the Walk task (a heading drawn per episode) on rough ground, `roughness` metres
  from its lowest to its highest point."""
  return walk(roughness=roughness, **kwargs)


@SUITE.add('benchmarking', 'hard')
def goto_rough(roughness=ROUGHNESS['hard'], **kwargs):
  """Returns the Goto task on rough ground, `roughness` metres from its lowest to its highest
  point."""
  return goto(roughness=roughness, **kwargs)


@SUITE.add('benchmarking', 'hard')
def goto_obstacles(obstacles=_OBSTACLES, goal_distance=_OBSTACLE_GOAL_DISTANCE, **kwargs):
  """Returns the Goto task with `obstacles` boxes drawn between the start and the goal, the
  first across the straight line to it. Goals are 4-8 m away, so that the first box fits
  between (see `terrain`)."""
  return goto(obstacles=obstacles, goal_distance=goal_distance, **kwargs)


# 1 while the torso tilts less than _UPRIGHT_DEVIATION, falling linearly to 0 upside down.
_upright = rewards.make_tolerance(bounds=(_UPRIGHT_COS, float('inf')), margin=1 + _UPRIGHT_COS,
                                  sigmoid='linear', value_at_margin=0)


def load_start_states(source):
  """A pool of start states for `Walk` (`start_states.load` with this Ant's sizes): read-only
  float64 (qpos [N, 15], qvel [N, 14])."""
  return start_state_pools.load(source, _FREEJOINT_QPOS + _NUM_JOINTS,
                                _FREEJOINT_QVEL + _NUM_JOINTS)


class Walk(ant_task.AntTask):
  """Walk along a heading in the world plane.

  reward = upright * (1 + 4 * move * straight) / 5, where
    upright:  1 while tilted less than 30 degrees, linearly down to 0 upside down;
    move:     speed along the heading, linear from 0 at 0 m/s to 1 at `target_speed` and above;
    straight: 1 with no sideways velocity, gaussian down to 0.1 at `drift_margin` (1 m/s) of
              drift.
  Standing upright without moving earns 0.2; walking straight at the target speed earns 1.
  The step that falls (and ends the episode) earns -`fall_cost` instead, 0 by default. Without
  it a fall costs only the reward that is no longer earned, about 0.2 to 1 a step, which a
  learner may trade for speed; a takeover-robust primitive is trained with a cost.

  Episodes start from the rest-like pose of every Ant task, or, given a pool of `start_states`
  (such as agents/tools/start_states.py records from the primitives at speed), from a state drawn
  uniformly from the pool with `start_probability`. That state is set exactly as recorded (qpos
  and qvel): torso position, world yaw, joint angles and every velocity. It is not re-yawed on
  purpose. A primitive reads the torso's world orientation and no command, so it meets a state of
  primitive i in exactly that world pose when it takes over from i; turned to another yaw, the
  state would walk along a heading that no primitive walks along. `start_index` says which state
  an episode started from (None: from rest).

  With a finite `change_interval` (on drawn headings) the heading turns every `change_interval`
  seconds on average (exponentially distributed, as Joystick's commands change) by a quarter
  turn either way or a half turn, each a third of the time: a policy then meets, mid-stride,
  every state in which one primitive takes over from another (agents/methods/takeover.py).
  """

  def __init__(self, heading=None, target_speed=_WALK_SPEED, random=None, *, start_states=None,
               start_probability=_START_PROBABILITY, fall_cost=0.0,
               change_interval=float('inf'), drift_margin=_DRIFT_MARGIN):
    """Initializes a Walk task.

    Args:
      heading: World heading in radians (0 is +x, pi/2 is +y); None draws one per episode.
      target_speed: Speed in m/s above which the move term is 1.
      random: Optional seed or `numpy.random.RandomState`.
      start_states: Optional pool of start states: a .npz file (path) or anything else that
        `load_start_states` reads. None: every episode starts from rest.
      start_probability: Chance in [0, 1] that an episode starts from the pool.
      fall_cost: Non-negative penalty: the reward of the step on which the Ant falls.
      change_interval: Mean seconds between heading changes; inf (the default) keeps the
        episode's heading. Only for drawn headings (`heading` None).
      drift_margin: Sideways speed (m/s) at which the straight term has fallen to 0.1; a
        smaller one pulls harder towards walking straight.

    Raises:
      ValueError: For an argument out of its range.
    """
    arguments.check_walk(heading, target_speed, start_probability, fall_cost, change_interval,
                         drift_margin)
    # Per control step: the chance that the heading turns (0 draws nothing at all).
    self._change_chance = _CONTROL_TIMESTEP / float(change_interval)
    self._fall_cost = float(fall_cost)
    self._start_states = None if start_states is None else load_start_states(start_states)
    self._start_probability = float(start_probability)
    self.start_index = None
    self._fixed_heading = heading
    self._target_speed = float(target_speed)
    self._move = rewards.make_tolerance(bounds=(self._target_speed, float('inf')),
                                        margin=self._target_speed, sigmoid='linear',
                                        value_at_margin=0)
    self._straight = rewards.make_tolerance(margin=float(drift_margin), value_at_margin=0.1,
                                            sigmoid='gaussian')
    self._set_heading(0.0 if heading is None else heading)
    super().__init__(random=random)

  COMMAND = 'heading'

  @property
  def fixed_heading(self):
    return self._fixed_heading

  @property
  def changes_command(self):
    return self._change_chance > 0

  def _set_heading(self, heading):
    self.heading = float(heading)
    self._cos, self._sin = math.cos(self.heading), math.sin(self.heading)
    self._set_world_command(self._cos, self._sin)

  def initialize_episode(self, physics):
    """Draws the heading (unless fixed), then starts from the pool or from rest."""
    if self._fixed_heading is None:
      self._set_heading(self.random.uniform(-np.pi, np.pi))
    self.start_index = None
    # Without a pool nothing more is drawn, so every seed gives the episodes it always gave.
    if self._start_states is not None and self.random.uniform() < self._start_probability:
      qpos, qvel = self._start_states
      self.start_index = int(self.random.randint(len(qpos)))
      physics.data.qpos[:] = qpos[self.start_index]
      physics.data.qvel[:] = qvel[self.start_index]
      self.draw_terrain(physics)
      base.Task.initialize_episode(self, physics)  # Not AntTask's: that draws the rest pose.
    else:
      super().initialize_episode(physics)

  def after_step(self, physics):
    super().after_step(physics)
    # Nothing is drawn without changes, so every seed keeps the episodes it always gave.
    if self._change_chance and self.random.random_sample() < self._change_chance:
      turn = _TURNS[self.random.randint(len(_TURNS))]
      self._set_heading(math.remainder(self.heading + turn, 2 * math.pi))

  def world_command(self):
    """The heading's unit vector (cos, sin) in the world frame."""
    return np.array([self._cos, self._sin])

  def _command_inputs(self, cos, sin):
    return cos, sin

  def command_vector(self, cos, sin):
    """The unit vector of the heading (in the torso's yaw frame, as the observation)."""
    return cos, sin

  def along_command(self, vx, vy, cos, sin):
    return ant_task.along(vx, vy, cos, sin)

  def reward(self, vx, vy, upright, cos, sin):
    """The reward (see the class) of walking at (vx, vy) along the heading (cos, sin)."""
    forward, sideways = ant_task.along(vx, vy, cos, sin)
    move, straight = self._move(forward), self._straight(sideways)
    reward = _upright(upright) * (1 + 4 * move * straight) / 5
    return self._fallen(upright, reward) if self._fall_cost else reward


class Goto(ant_task.AntTask):
  """Walk to a goal point and stop there.

  reward = upright * (proximity + arrived * still + (1 - arrived) * approach) / 2, where
    proximity: 1 within `goal_radius` of the goal, linearly down to 0 at 10 m beyond it;
    approach:  velocity towards the goal, linear from 0 at 0 m/s to 1 at 1.5 m/s and above;
    still:     1 below 0.1 m/s of horizontal speed, gaussian down to 0.1 at 1.1 m/s;
    arrived:   1 within `goal_radius`, gaussian down to 0.1 at twice the radius. It hands the
               reward over from approaching to standing still.
  Only standing still at the goal earns 1. The goal is read from the mocap body `goal` at every
  step, so moving it (in code or by dragging it in the viewer) retargets the task.
  """

  def __init__(self, goal=None, goal_distance=_GOAL_DISTANCE, goal_radius=GOAL_RADIUS,
               random=None):
    """Initializes a Goto task.

    Args:
      goal: Fixed goal `(x, y)` in metres; None draws one per episode.
      goal_distance: `(min, max)` distance from the start at which goals are drawn.
      goal_radius: Success radius in metres.
      random: Optional seed or `numpy.random.RandomState`.
    """
    self._fixed_goal = arguments.check_goto(goal, goal_distance, goal_radius)
    low, high = goal_distance
    self._goal_distance = (float(low), float(high))
    self._goal_radius = radius = float(goal_radius)
    self._proximity = rewards.make_tolerance(bounds=(0, radius), margin=_PROXIMITY_MARGIN,
                                             sigmoid='linear', value_at_margin=0)
    self._approach = rewards.make_tolerance(bounds=(_APPROACH_SPEED, float('inf')),
                                            margin=_APPROACH_SPEED, sigmoid='linear',
                                            value_at_margin=0)
    self._still = rewards.make_tolerance(bounds=(0, _STILL_SPEED), margin=1.0,
                                         value_at_margin=0.1, sigmoid='gaussian')
    self._arrived = rewards.make_tolerance(bounds=(0, radius), margin=radius,
                                           value_at_margin=0.1, sigmoid='gaussian')
    super().__init__(random=random)

  def initialize_episode(self, physics):
    if self._fixed_goal is None:
      angle = self.random.uniform(-np.pi, np.pi)
      distance = self.random.uniform(*self._goal_distance)
      goal = distance * np.array([np.cos(angle), np.sin(angle)])
    else:
      goal = self._fixed_goal
    physics.set_goal_position(goal)
    super().initialize_episode(physics)

  COMMAND = 'goal'

  @property
  def goal_radius(self):
    return self._goal_radius

  # The inputs are the vector (gx, gy) from the torso to the goal, in the world frame: the goal
  # is the command.

  def _inputs(self, physics):
    return physics.goal_vector()

  def _rollout_inputs(self, qpos, goal, command):
    del command
    if goal is None:
      raise ValueError('Goto needs the goal.')
    goal = np.asarray(goal, np.float64)
    # A free body's world position is its joint's position.
    return goal[..., 0] - qpos[..., 0], goal[..., 1] - qpos[..., 1]

  def command_vector(self, gx, gy):
    """The vector from the torso to the goal (in the torso's yaw frame, as the observation)."""
    return gx, gy

  def along_command(self, vx, vy, gx, gy):
    """Speed towards the goal, and across that direction."""
    xp = rewards.functions(vx)
    distance = xp.hypot(gx, gy)
    distance = xp.where(distance > 0, distance, 1.0)
    return ant_task.along(vx, vy, gx / distance, gy / distance)

  def success(self, physics):
    """Whether the torso is within the goal radius (success when true at the episode's end)."""
    return physics.goal_distance() <= self._goal_radius

  def reward(self, vx, vy, upright, gx, gy):
    """The reward (see the class) of moving at (vx, vy) with the goal at (gx, gy) from the
    torso."""
    xp = rewards.functions(vx)
    distance = xp.hypot(gx, gy)
    towards = (vx * gx + vy * gy) / xp.maximum(distance, 1e-6)
    arrived = self._arrived(distance)
    shaped = (self._proximity(distance) + arrived * self._still(xp.hypot(vx, vy)) +
              (1 - arrived) * self._approach(towards))
    return _upright(upright) * shaped / 2


class Joystick(ant_task.AntTask):
  """Follow a velocity command on the plane that changes at random times.

  Every `change_interval` seconds on average (exponentially distributed, as in MuJoCo Playground's
  joystick tasks) a new command is drawn: a uniform heading, and a speed that is 0 (stand) with
  `stand_probability`, `top_speed` with `full_speed_probability`, else uniform in [0, top_speed].
  Reversals and sharp turns at full speed are therefore common. The `command` observation is the
  commanded velocity divided by `top_speed`, in the torso's yaw frame.

  reward = upright * (1 + 4 * track) / 5, where
    upright: as in Walk;
    track:   for a command of speed s > 0 along the unit vector u, move * straight: move is 1 at a
             speed of s along u, falling linearly to 0 at 0 and at 2s (a kernel as wide as the
             command), and straight is a gaussian of the speed across u, 0.1 at min(1, s) m/s
             (at least 0.3). For a standing command, a gaussian of the horizontal speed, 0.1 at
             `still_margin` (0.3 m/s).
  At full speed this is Walk's reward along u, which PPO learns (but for speeds above s, which
  lose move here). Scaled by the command, standing still earns none of the track term of any
  moving command, so that a slow command cannot be met by standing: a gaussian kernel of the
  velocity error, 0.1 at an error of the commanded speed, was tried first and taught PPO to stand
  (0.0 m/s after 1.6M steps). Tracking exactly earns 1, standing upright 0.2.
  The step that falls earns -`fall_cost` instead, as in Walk.

  With `push_speed` > 0 the torso is kicked, every `push_interval` seconds on average, by a
  horizontal velocity of that size in a uniform direction.
  """

  COMMAND = 'velocity'
  changes_command = True

  def __init__(self, top_speed=_WALK_SPEED, change_interval=_CHANGE_INTERVAL,
               stand_probability=_STAND_PROBABILITY,
               full_speed_probability=_FULL_SPEED_PROBABILITY, push_speed=0.0,
               push_interval=_PUSH_INTERVAL, fall_cost=0.0, random=None, curriculum=None,
               still_margin=_MIN_MARGIN):
    """Initializes a Joystick task.

    Args:
      top_speed: The largest commanded speed (m/s): the top of the walk reward's range.
      change_interval: Mean seconds between command changes; inf keeps the first command.
      stand_probability: Share of drawn commands that are zero.
      full_speed_probability: Share of drawn commands at `top_speed`.
      push_speed: Size (m/s) of the random horizontal kicks; 0 turns them off.
      push_interval: Mean seconds between kicks.
      fall_cost: Non-negative penalty: the reward of the step on which the Ant falls.
      random: Optional seed or `numpy.random.RandomState`.
      curriculum: None, a name of `CURRICULA`, or its stages: (start step, arguments) pairs with
        rising starts, the first at 0, each setting some of `change_interval`,
        `stand_probability`, `full_speed_probability`, `push_speed` and `push_interval` over
        the ones given here. The task starts on the first stage; `set_stage` moves it on.
      still_margin: The horizontal speed (m/s) at which a standing command's track term has
        fallen to 0.1.
    """
    arguments.check_joystick(top_speed, fall_cost, still_margin)
    self._top_speed = float(top_speed)
    self._fall_cost = float(fall_cost)
    # The track term of a standing command: a gaussian of the horizontal speed.
    self._still = rewards.make_tolerance(margin=float(still_margin), value_at_margin=0.1,
                                         sigmoid='gaussian')
    self._arguments = dict(change_interval=change_interval, stand_probability=stand_probability,
                           full_speed_probability=full_speed_probability, push_speed=push_speed,
                           push_interval=push_interval)
    self._configure(**self._arguments)
    self._stages = arguments.curriculum_stages(curriculum)
    for index in range(len(self._stages)):  # Every stage is checked now, not when it comes.
      self.set_stage(index)
    self.set_stage(0)
    self.set_command((0.0, 0.0))
    super().__init__(random=random)

  def _configure(self, change_interval, stand_probability, full_speed_probability, push_speed,
                 push_interval):
    """Checks and sets the command distribution and the pushes."""
    arguments.check_commands(change_interval, stand_probability, full_speed_probability,
                             push_speed, push_interval)
    # Per control step: the chance that the command changes, and that a push comes.
    self._change_chance = _CONTROL_TIMESTEP / float(change_interval)
    self._push_chance = _CONTROL_TIMESTEP / float(push_interval)
    self._stand_probability = float(stand_probability)
    self._full_speed_probability = float(full_speed_probability)
    self._push_speed = float(push_speed)

  @property
  def stages(self):
    """The curriculum's stages, ((start step, arguments), ...); () without one."""
    return self._stages

  @property
  def stage(self):
    """The index of the curriculum stage the task is on (0 without a curriculum)."""
    return self._stage

  def set_stage(self, index):
    """Puts the task on stage `index` of its curriculum, from the next draw on."""
    if not self._stages:
      if index != 0:
        raise ValueError('This joystick task has no curriculum; its only stage is 0.')
      self._stage = 0
      return
    if not 0 <= index < len(self._stages):
      raise ValueError(f'stage must be in [0, {len(self._stages)}), got {index!r}.')
    try:
      self._configure(**dict(self._arguments, **self._stages[index][1]))
    except ValueError as e:
      raise ValueError(f'curriculum stage {index}: {e}') from None
    self._stage = int(index)

  @property
  def top_speed(self):
    return self._top_speed

  @property
  def velocity_command(self):
    """The commanded velocity (vx, vy) in the world frame, m/s."""
    return self._command.copy()

  @property
  def push_speed(self):
    """The size of the random kicks (m/s); 0: none."""
    return self._push_speed

  def world_command(self):
    """The commanded velocity (vx, vy) in the world frame, m/s."""
    return self._command.copy()

  def set_command(self, velocity):
    """Commands the world-frame velocity (vx, vy) in m/s, up to `top_speed` in size.

    The next random change comes as drawn; an evaluation that sets its own commands builds the
    task with `change_interval=inf`.
    """
    self._command, _ = arguments.check_velocity(velocity, self._top_speed)
    self._set_world_command(*self._command.tolist())

  def _draw_command(self):
    choice, heading, share = self.random.uniform(size=3)
    speed = (0.0 if choice < self._stand_probability else
             self._top_speed if choice < self._stand_probability + self._full_speed_probability
             else share * self._top_speed)
    angle = (2 * heading - 1) * np.pi
    self.set_command((speed * math.cos(angle), speed * math.sin(angle)))

  def initialize_episode(self, physics):
    """Starts from rest, as every Ant task does, with a drawn command."""
    super().initialize_episode(physics)
    self._draw_command()

  def draw_push(self):
    """This step's kick, the (vx, vy) to add to the torso's velocity in m/s, or None."""
    # Nothing is drawn without pushes, so their argument leaves the episodes of a seed alone.
    if self._push_speed and self.random.uniform() < self._push_chance:
      angle = self.random.uniform(-np.pi, np.pi)
      return self._push_speed * np.array([math.cos(angle), math.sin(angle)])
    return None

  def before_step(self, action, physics):
    super().before_step(action, physics)
    kick = self.draw_push()
    if kick is not None:
      physics.data.qvel[:2] += kick
      # The step's first mj_step2 reads the velocity stage of the last mj_step1: redone for the
      # kicked velocity, the step is mj_step's from the kicked state, as a mujoco.batch step is.
      mj.mj_step1(physics.model.ptr, physics.data.ptr)

  def after_step(self, physics):
    super().after_step(physics)  # dm_control's: colours the Ant by reward, where asked.
    # random_sample() is uniform()'s draw (0 + 1 * it, exactly) at a sixth of its cost.
    if self.random.random_sample() < self._change_chance:
      self._draw_command()

  def _command_inputs(self, x, y):
    """The command (x, y), whether it moves, its speed, its unit vector (ux, uy) and its drift
    margin. A standing command gets a speed of 1, whose values `where` then drops."""
    xp = rewards.functions(x)
    speed = xp.hypot(x, y)
    moving = speed > 0
    speed = xp.where(moving, speed, 1.0)
    drift = xp.maximum(_MIN_MARGIN, xp.minimum(_DRIFT_MARGIN, speed))
    return x, y, moving, speed, x / speed, y / speed, drift

  def command_vector(self, x, y, *unused):
    """The commanded velocity over `top_speed` (in the torso's yaw frame, as the observation)."""
    return x / self._top_speed, y / self._top_speed

  def along_command(self, vx, vy, x, y, moving, speed, ux, uy, drift):
    """Speed along the command and across it; for a standing command, 0 and the whole speed."""
    del x, y, speed, drift
    xp = rewards.functions(vx)
    along, across = ant_task.along(vx, vy, ux, uy)
    return xp.where(moving, along, 0.0), xp.where(moving, across, xp.hypot(vx, vy))

  def reward(self, vx, vy, upright, x, y, moving, speed, ux, uy, drift):
    """The reward (see the class) of moving at (vx, vy) under the command (x, y)."""
    del x, y
    xp = rewards.functions(vx)
    along, across = ant_task.along(vx, vy, ux, uy)
    move = rewards.linear(along, (speed, speed), speed, value_at_margin=0.0)
    straight = rewards.gaussian(across, (0.0, 0.0), drift, value_at_margin=0.1)
    track = xp.where(moving, move * straight, self._still(xp.hypot(vx, vy)))
    reward = _upright(upright) * (1 + 4 * track) / 5
    return self._fallen(upright, reward) if self._fall_cost else reward


def rollout_fallen(qpos):
  """`Physics.has_fallen` for batches of qpos [..., nq]: the torso's z-axis below the horizon."""
  return rollout_upright(qpos) < _FALLEN_UPRIGHT
