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

import collections
import collections.abc
import functools
import importlib.resources
import math

from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_control.utils import xml_tools
from lxml import etree
import mujoco as mj
import numpy as np

from locogen_suite import rewards
from locogen_suite import start_states as start_state_pools
from locogen_suite.frames import rollout_orientation, rollout_upright, to_yaw_frame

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
_STAGE_ARGUMENTS = ('change_interval', 'stand_probability', 'full_speed_probability',
                    'push_speed', 'push_interval')
# The drift margin of a command slower than _DRIFT_MARGIN is its speed, down to this; a standing
# command's speed margin is this too (m/s).
_MIN_MARGIN = 0.3

# The torso's z-axis pointing below the horizon is a fall: the Ant cannot right itself.
_FALLEN_UPRIGHT = 0.0
_UPRIGHT_DEVIATION = 30  # Degrees of tilt that still earn the full upright reward.
_UPRIGHT_COS = math.cos(math.radians(_UPRIGHT_DEVIATION))
_INIT_HEIGHT = 0.75  # High enough that no leg pose touches the floor.

_NUM_JOINTS = 8
_FREEJOINT_QPOS = 7
_FREEJOINT_QVEL = 6

# Walk episodes given a pool of start states (see `Walk`) start from one with this probability,
# so that half of them still start from rest, as the primitives were trained.
_START_PROBABILITY = 0.5
# A heading change turns a quarter either way or reverses, so the heading stays on one of the four
# primitives' axes when it starts on one, and every change is a takeover of one by another.
_TURNS = (np.pi / 2, np.pi, -np.pi / 2)

# The fixed-heading walk tasks and the world heading (radians) each walks along.
HEADINGS = {'walk_pos_x': 0.0, 'walk_neg_x': np.pi, 'walk_pos_y': np.pi / 2,
            'walk_neg_y': -np.pi / 2}

# The models, in the resource package locogen_suite.models (the xml/ folder): the robot, the arena
# it is put into, and the folder of assets that both include.
_MODELS = 'locogen_suite.models'
_ROBOT_FILE = 'ant.xml'
_ARENA_FILE = 'locogen_arena.xml'
_ASSET_FOLDER = 'common'
_GENERATED_HEADER = b"""<!--
  locogen_ant: the model of the locogen_suite domain of that name, written out for loading by
  path. Do not edit: it is generated from ant.xml (the robot) and locogen_arena.xml (floor, light,
  cameras, goal) by locogen_suite.locogen_ant.get_model_and_assets(), which the tasks build their
  model with. Edit those, then rewrite this file with the command in
  tests/locogen_suite/test_model_files.py, which checks that it is up to date.
-->
"""

SUITE = containers.TaggedTasks()


def _model_file(*path):
  return importlib.resources.files(_MODELS).joinpath(*path).read_bytes()


def get_model_and_assets(goal=True):
  """Returns the model XML string and the dict of assets.

  The model is assembled from the robot (xml/ant.xml) and the arena (xml/locogen_arena.xml): the
  robot's root body takes the place of the arena's `robot` body, with that body's position and
  cameras, and gains a free joint. The robot's defaults, actuators and sensors
  join the arena's, in the order the suite's model has always had, and its compiler settings
  (angles in radians) apply to both, so the result is the same model as before the robot had a
  file of its own. xml/locogen_ant.xml is this model written out.

  Args:
    goal: Whether to keep the goal marker. Walk tasks drop it, so that it neither shows nor costs.
  """
  parser = etree.XMLParser(remove_blank_text=True)
  arena = etree.XML(_model_file(_ARENA_FILE), parser)
  robot = etree.XML(_model_file(_ROBOT_FILE), parser)
  arena.set('model', 'locogen_ant')
  worldbody = arena.find('worldbody')
  included = {element.get('file') for element in arena.iterfind('include')}
  for section in list(robot):  # A copy: the loop moves elements out of `robot`.
    if not isinstance(section.tag, str):  # A comment.
      continue
    if section.tag == 'include':
      if section.get('file') not in included:
        worldbody.addprevious(section)
    elif section.tag == 'compiler':  # How the robot's numbers read: first, before any use.
      arena.insert(0, section)
    elif section.tag == 'default':
      worldbody.addprevious(section)
    elif section.tag == 'worldbody':
      (root_body,) = section.iterfind('body')
      # The arena places the robot; the robot names its root body (and may give it a class).
      mount = xml_tools.find_element(arena, 'body', 'robot')
      placement = {key: value for key, value in mount.attrib.items() if key != 'name'}
      mount.attrib.clear()
      mount.attrib.update(root_body.attrib)
      mount.attrib.update(placement)
      # The suite lets the whole robot move (qpos[:7], qvel[:6]), as an arena that attaches a
      # dm_control walker gives it a free joint.
      mount.insert(0, etree.Element('freejoint', name='root'))
      mount.extend(list(root_body))
    else:
      arena.append(section)
  if not goal:
    goal_body = xml_tools.find_element(arena, 'body', 'goal')
    goal_body.getparent().remove(goal_body)
  return _GENERATED_HEADER + etree.tostring(arena, pretty_print=True), model_assets()


def model_assets():
  """Returns the assets the models include (`./common/*.xml`), keyed as the includes name them."""
  common = importlib.resources.files(_MODELS).joinpath(_ASSET_FOLDER)
  return {f'./{_ASSET_FOLDER}/{entry.name}': entry.read_bytes()
          for entry in sorted(common.iterdir(), key=lambda entry: entry.name)
          if entry.name.endswith('.xml')}


@functools.lru_cache(maxsize=4)
def _compiled(xml, assets):
  """The model of `xml` with `assets` ((name, bytes) pairs); keyed by their contents."""
  return mujoco.wrapper.MjModel.from_xml_string(xml, dict(assets))


def _environment(task, goal, time_limit, environment_kwargs):
  # NaN would never end an episode, and 0 or less would end it after one step.
  if np.ndim(time_limit) != 0 or np.asarray(time_limit).dtype.kind not in 'iuf':
    raise ValueError(f'time_limit must be a number of seconds (inf: no limit), got '
                     f'{time_limit!r}.')
  if not time_limit > 0:
    raise ValueError(f'time_limit must be positive (inf: no limit), got {time_limit!r}.')
  xml, assets = get_model_and_assets(goal=goal)
  # Each environment gets its own copy of a model compiled once per process: a batch of 256
  # environments is made in a fraction of a second instead of 40 compilations' worth.
  physics = Physics.from_model(_compiled(xml, tuple(sorted(assets.items()))).copy())
  return control.Environment(physics, task, time_limit=time_limit,
                             control_timestep=_CONTROL_TIMESTEP,
                             **(environment_kwargs or {}))


@SUITE.add('benchmarking')
def walk(heading=None, target_speed=_WALK_SPEED, time_limit=_WALK_TIME_LIMIT, random=None,
         environment_kwargs=None, start_states=None, start_probability=_START_PROBABILITY,
         fall_cost=0.0, change_interval=float('inf'), drift_margin=_DRIFT_MARGIN):
  """Returns the Walk task: walk along `heading` (radians), drawn per episode if None.

  With `start_states` (a pool of recorded states: see `Walk`), each episode starts from one of
  them with `start_probability`. `fall_cost` is the reward's penalty for the step that falls.
  With a finite `change_interval` (drawn headings only) the heading turns mid-episode.
  `drift_margin` is the sideways speed at which the straight term has fallen to 0.1. The four
  fixed-heading tasks take the same arguments.
  """
  task = Walk(heading=heading, target_speed=target_speed, random=random,
              start_states=start_states, start_probability=start_probability,
              fall_cost=fall_cost, change_interval=change_interval,
              drift_margin=drift_margin)
  return _environment(task, False, time_limit, environment_kwargs)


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
             curriculum=None, still_margin=_MIN_MARGIN):
  """Returns the Joystick task: track a velocity command that changes at random times.

  Pushes (`push_speed` m/s kicks, about 0.5 for a firm shove) are off by default. `curriculum`
  (a name of `CURRICULA`, or its stages) trains on its first stage until a run moves it on.
  """
  task = Joystick(top_speed=top_speed, change_interval=change_interval,
                  stand_probability=stand_probability,
                  full_speed_probability=full_speed_probability, push_speed=push_speed,
                  push_interval=push_interval, fall_cost=fall_cost, random=random,
                  curriculum=curriculum, still_margin=still_margin)
  return _environment(task, False, time_limit, environment_kwargs)


@SUITE.add('benchmarking')
def goto(goal=None, goal_distance=_GOAL_DISTANCE, goal_radius=GOAL_RADIUS,
         time_limit=_GOTO_TIME_LIMIT, random=None, environment_kwargs=None):
  """Returns the Goto task: reach `goal=(x, y)`, drawn per episode if None, and stop there."""
  task = Goto(goal=goal, goal_distance=goal_distance, goal_radius=goal_radius, random=random)
  return _environment(task, True, time_limit, environment_kwargs)


class Physics(mujoco.Physics):
  """Physics simulation with the quantities the Ant tasks talk about."""

  def _reload_from_data(self, data):
    super()._reload_from_data(data)
    # Views into mjData are made once here (they stay valid for the life of `data`), so the hot
    # path does no lookups by name and no wrapper attribute access.
    model, raw = self.model, self.data.ptr
    self._model_ptr, self._data_ptr = model.ptr, raw
    torso = model.name2id('torso', 'body')
    self._qpos, self._qvel, self._ctrl = raw.qpos, raw.qvel, raw.ctrl
    self._qvel_xy = raw.qvel[:2]
    self._ctrl_low, self._ctrl_high = model.actuator_ctrlrange.T.tolist()
    self._torso_xpos, self._torso_xmat = raw.xpos[torso], raw.xmat[torso]
    self._torso_xy, self._torso_z = raw.xpos[torso, :2], raw.xpos[torso, 2:]
    sensor = {name: model.sensor_adr[model.name2id(name, 'sensor')]
              for name in ('torso_velocimeter', 'torso_gyro')}
    self._local_velocity = raw.sensordata[sensor['torso_velocimeter']:][:3]
    self._angular_velocity = raw.sensordata[sensor['torso_gyro']:][:3]
    goal = mj.mj_name2id(model.ptr, mj.mjtObj.mjOBJ_BODY, 'goal')
    # Walk tasks' models have no goal.
    self._goal_xy = raw.mocap_pos[model.body_mocapid[goal], :2] if goal >= 0 else None
    # MuJoCo counts (and recovers from, by resetting) non-finite positions, velocities and
    # accelerations. mj_resetData zeroes the counters, so any count means a divergence since
    # the last reset.
    self._divergence_warnings = [raw.warning[w] for w in (
        mj.mjtWarning.mjWARN_BADQPOS, mj.mjtWarning.mjWARN_BADQVEL, mj.mjtWarning.mjWARN_BADQACC)]

  def step(self, nstep=1):
    """Advances the physics by `nstep` substeps.

    mj_step2 + mj_step + mj_step1 keeps mjData in sync with qpos/qvel at the end, as dm_control's
    legacy step does, without its per-step copy of every warning counter: divergence is read off
    the counters by `diverged()` and ends the episode instead of raising.
    """
    mj.mj_step2(self._model_ptr, self._data_ptr)
    if nstep > 1:
      mj.mj_step(self._model_ptr, self._data_ptr, nstep - 1)
    mj.mj_step1(self._model_ptr, self._data_ptr)

  def set_clipped_control(self, action):
    """Sets the controls to `action` (a sequence of floats) clipped to the control range."""
    # Plain float comparisons: for 8 numbers, 3x cheaper than np.clip.
    self._ctrl[:] = [low if x < low else high if x > high else x
                     for x, low, high in zip(action, self._ctrl_low, self._ctrl_high)]

  def diverged(self):
    """Returns True if the simulation blew up (and MuJoCo reset it) since the last reset."""
    first, second, third = self._divergence_warnings
    return bool(first.number or second.number or third.number)

  def horizontal_velocity(self):
    """Returns the torso's horizontal velocity in the world frame, as floats (vx, vy)."""
    vx, vy = self._qvel_xy.tolist()
    return vx, vy

  def torso_position(self):
    """Returns the torso's position (x, y, z) in the world frame."""
    return self._torso_xpos.copy()

  def torso_height(self):
    """Returns the torso's height above the floor (world z) as a 1-element array."""
    return self._torso_z.copy()

  def torso_orientation(self):
    """Returns the torso's rotation matrix (torso to world frame), flattened row-major."""
    return self._torso_xmat.copy()

  def torso_upright(self):
    """Returns the world z-component of the torso's z-axis: 1 upright, -1 upside down."""
    return self._torso_xmat[8]

  def torso_yaw(self):
    """Returns the heading of the torso's x-axis in the world plane (radians from world +x)."""
    return math.atan2(self._torso_xmat[3], self._torso_xmat[0])

  def torso_world_velocity(self):
    """Returns the torso's linear velocity (vx, vy, vz) in the world frame."""
    # A free joint's linear velocity is expressed in the world frame.
    return self._qvel[:3].copy()

  def torso_local_velocity(self):
    """Returns the torso's linear velocity in the torso frame (the `torso_velocity` observation)."""
    return self._local_velocity.copy()

  def torso_local_angular_velocity(self):
    """Returns the torso's angular velocity in the torso frame (the `torso_angular_velocity`
    observation)."""
    return self._angular_velocity.copy()

  def velocity_along(self, cos, sin):
    """Returns the torso's horizontal velocity along the world direction (cos, sin), a unit
    vector, and across it (left positive), in m/s."""
    vx, vy = self.horizontal_velocity()
    return vx * cos + vy * sin, vy * cos - vx * sin

  def joint_angles(self):
    """Returns the 8 hinge angles (radians), hips and ankles in actuator order."""
    return self._qpos[_FREEJOINT_QPOS:].copy()

  def joint_velocities(self):
    """Returns the 8 hinge velocities (radians/s), in the order of `joint_angles`."""
    return self._qvel[_FREEJOINT_QVEL:].copy()

  def has_fallen(self):
    """Returns True once the torso has tipped past horizontal."""
    return self._torso_xmat[8] < _FALLEN_UPRIGHT

  def egocentric(self, vector):
    """Rotates a world-plane vector (x, y) into the torso's yaw frame."""
    return to_yaw_frame(self._torso_xmat, vector)

  def goal_position(self):
    """Returns the goal's (x, y): read from the mocap body, so moving it retargets the task."""
    if self._goal_xy is None:
      raise ValueError('This model has no goal; use a goto task.')
    return self._goal_xy.copy()

  def set_goal_position(self, xy):
    """Moves the goal marker (the mocap body) to `xy`."""
    self.goal_position()  # Raises if there is no goal.
    self._goal_xy[:] = xy

  def goal_vector(self):
    """Returns the horizontal vector (x, y) from the torso to the goal, in the world frame, as
    floats."""
    if self._goal_xy is None:
      raise ValueError('This model has no goal; use a goto task.')
    gx, gy = self._goal_xy.tolist()
    tx, ty = self._torso_xy.tolist()
    return gx - tx, gy - ty

  def goal_distance(self):
    """Returns the horizontal distance (m) from the torso to the goal."""
    return math.hypot(*self.goal_vector())


# 1 while the torso tilts less than _UPRIGHT_DEVIATION, falling linearly to 0 upside down.
_upright = rewards.make_tolerance(bounds=(_UPRIGHT_COS, float('inf')), margin=1 + _UPRIGHT_COS,
                                  sigmoid='linear', value_at_margin=0)


def _upright_reward(physics):
  return _upright(float(physics.torso_upright()))


def _check_finite(name, value):
  # A string or a complex number would otherwise fail inside numpy, naming nothing.
  if np.asarray(value).dtype.kind not in 'iuf':
    raise ValueError(f'{name} must be a real number or numbers, got {value!r}.')
  if not np.all(np.isfinite(value)):
    raise ValueError(f'{name} must be finite, got {value!r}.')


class _AntTask(base.Task):
  """What every Ant task shares: start pose, proprioception, action checks and termination.

  `COMMAND` says what the `command` observation holds: 'heading' (the unit vector of a heading)
  or 'goal' (the vector to the goal). Agents read it, and `fixed_heading` and `goal_radius`,
  instead of keeping their own copies of these facts.
  """

  COMMAND = None
  fixed_heading = None  # The world heading of a task that walks along one, else None.
  goal_radius = None  # The success radius of a task with a goal, else None.
  changes_command = False  # Whether after_step may change the command mid-episode.

  def initialize_episode(self, physics):
    """Starts upright above the origin at a random yaw, with every joint at a random angle."""
    yaw = self.random.uniform(-np.pi, np.pi)
    qpos = physics.data.qpos
    qpos[:3] = 0.0, 0.0, _INIT_HEIGHT
    qpos[3:7] = np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)
    lower, upper = physics.model.jnt_range[1:].T
    qpos[_FREEJOINT_QPOS:] = self.random.uniform(lower, upper)
    physics.data.qvel[:] = 0.1 * self.random.randn(physics.model.nv)
    super().initialize_episode(physics)

  def before_step(self, action, physics):
    """Checks the action, then applies it clipped to the actuators' range (+-1)."""
    action = np.asarray(action)
    if action.dtype.kind not in 'biuf':  # float64 conversion would drop an imaginary part.
      raise ValueError(f'Action must be real numbers, got dtype {action.dtype}: {action!r}.')
    if action.shape != (_NUM_JOINTS,):
      raise ValueError(f'Action must have shape ({_NUM_JOINTS},), got {action.shape}.')
    values = action.tolist()
    if not all(map(math.isfinite, values)):  # 5x faster than numpy for 8 numbers.
      raise ValueError(f'Action contains NaN or inf: {action!r}.')
    physics.set_clipped_control(values)

  def get_termination(self, physics):
    """Ends the episode (discount 0) when the Ant falls over or the simulation diverges."""
    if physics.has_fallen() or physics.diverged():
      return 0.0
    return None

  def get_observation(self, physics):
    """Returns the proprioceptive observations shared by all tasks, plus this task's command."""
    obs = collections.OrderedDict()
    obs['joint_angles'] = physics.joint_angles()
    obs['joint_velocities'] = physics.joint_velocities()
    obs['torso_height'] = physics.torso_height()
    obs['torso_orientation'] = physics.torso_orientation()
    obs['torso_velocity'] = physics.torso_local_velocity()
    obs['torso_angular_velocity'] = physics.torso_local_angular_velocity()
    obs['command'] = self.command(physics)
    return obs

  def command(self, physics):
    raise NotImplementedError

  def rollout_observation(self, qpos, qvel, goal=None, command=None):
    """`get_observation` for batches of states, such as a planner's rollouts.

    Args:
      qpos: [..., nq] joint positions; the torso's pose is the free joint's (its first 7).
      qvel: [..., nv] joint velocities, with the same leading dimensions.
      goal: [..., 2] goal (x, y), for tasks with one (rollouts do not carry the mocap goal).
      command: [..., 2] each state's `world_command()`, for states of several episodes of a
        task whose command is not the goal (a batch of environments); None: this episode's.

    Returns:
      An OrderedDict of [..., size] arrays, equal (to rounding) to `get_observation` of a physics
      in each state. The two velocity sensors sit at the torso's origin, in its frame, so they are
      the free joint's velocities in that frame; they are read from qvel, not from the
      rollout's sensordata, which MuJoCo records before each step's integration.
    """
    orientation = rollout_orientation(qpos)
    rotation = orientation.reshape(*orientation.shape[:-1], 3, 3)
    obs = collections.OrderedDict()
    obs['joint_angles'] = qpos[..., _FREEJOINT_QPOS:]
    obs['joint_velocities'] = qvel[..., _FREEJOINT_QVEL:]
    obs['torso_height'] = qpos[..., 2:3]
    obs['torso_orientation'] = orientation
    # A free joint's linear velocity is in the world frame, its angular velocity in the body's.
    obs['torso_velocity'] = np.einsum('...ji,...j->...i', rotation, qvel[..., :3])
    obs['torso_angular_velocity'] = qvel[..., 3:6]
    obs['command'] = self.rollout_command(qpos, orientation, goal, command)
    return obs

  def rollout_command(self, qpos, orientation, goal, command=None):
    raise NotImplementedError

  def world_command(self):
    """This episode's command as the rollout twins' `command` takes it (None: the goal's)."""
    return None

  def command_velocity(self, physics):
    """Returns the torso's horizontal speed along the command and across it (m/s)."""
    raise NotImplementedError

  def rollout_command_velocity(self, qpos, qvel, goal=None, command=None):
    """`command_velocity` for batches of states (arguments as `rollout_observation`'s): two
    [...] arrays, along the command and across it."""
    raise NotImplementedError


def load_start_states(source):
  """A pool of start states for `Walk` (`start_states.load` with this Ant's sizes): read-only
  float64 (qpos [N, 15], qvel [N, 14])."""
  return start_state_pools.load(source, _FREEJOINT_QPOS + _NUM_JOINTS,
                                _FREEJOINT_QVEL + _NUM_JOINTS)


class Walk(_AntTask):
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
  (such as agents/start_states.py records from the primitives at speed), from a state drawn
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
    if (np.ndim(change_interval) != 0 or np.asarray(change_interval).dtype.kind not in 'iuf' or
        not change_interval > 0):
      raise ValueError(f'change_interval must be a positive number of seconds (inf: no '
                       f'changes), got {change_interval!r}.')
    if heading is not None and math.isfinite(change_interval):
      raise ValueError('change_interval is for the walk task, whose heading is drawn: a task '
                       f'with the fixed heading {heading!r} keeps it.')
    _check_finite('drift_margin', drift_margin)
    if np.ndim(drift_margin) != 0 or not drift_margin > 0:
      raise ValueError(f'drift_margin must be a positive speed in m/s, got {drift_margin!r}.')
    # Per control step: the chance that the heading turns (0 draws nothing at all).
    self._change_chance = _CONTROL_TIMESTEP / float(change_interval)
    _check_finite('fall_cost', fall_cost)
    if np.ndim(fall_cost) != 0 or fall_cost < 0:
      raise ValueError(f'fall_cost must be >= 0, got {fall_cost!r}.')
    self._fall_cost = float(fall_cost)
    _check_finite('start_probability', start_probability)
    if np.ndim(start_probability) != 0 or not 0 <= start_probability <= 1:
      raise ValueError(f'start_probability must be a number in [0, 1], got '
                       f'{start_probability!r}.')
    self._start_states = None if start_states is None else load_start_states(start_states)
    self._start_probability = float(start_probability)
    self.start_index = None
    if heading is not None:
      _check_finite('heading', heading)
    _check_finite('target_speed', target_speed)
    if target_speed <= 0:
      raise ValueError(f'target_speed must be positive, got {target_speed!r}.')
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
      base.Task.initialize_episode(self, physics)  # Not _AntTask's: that draws the rest pose.
    else:
      super().initialize_episode(physics)

  def after_step(self, physics):
    super().after_step(physics)
    # Nothing is drawn without changes, so every seed keeps the episodes it always gave.
    if self._change_chance and self.random.random_sample() < self._change_chance:
      turn = _TURNS[self.random.randint(len(_TURNS))]
      self._set_heading(math.remainder(self.heading + turn, 2 * math.pi))

  def command(self, physics):
    """The unit vector of the heading, in the torso's yaw frame."""
    return physics.egocentric((self._cos, self._sin))

  def world_command(self):
    """The heading's unit vector (cos, sin) in the world frame."""
    return np.array([self._cos, self._sin])

  def _rollout_heading(self, command):
    if command is None:
      return self._cos, self._sin
    command = np.asarray(command, np.float64)
    return command[..., 0], command[..., 1]

  def rollout_command(self, qpos, orientation, goal, command=None):
    del qpos, goal
    vector = (self._cos, self._sin) if command is None else command
    return to_yaw_frame(orientation, np.broadcast_to(vector, orientation.shape[:-1] + (2,)))

  def command_velocity(self, physics):
    return physics.velocity_along(self._cos, self._sin)

  def rollout_command_velocity(self, qpos, qvel, goal=None, command=None):
    del qpos, goal
    cos, sin = self._rollout_heading(command)
    vx, vy = qvel[..., 0], qvel[..., 1]
    return vx * cos + vy * sin, vy * cos - vx * sin

  def get_reward(self, physics):
    if self._fall_cost and physics.has_fallen():
      return -self._fall_cost
    forward, sideways = physics.velocity_along(self._cos, self._sin)
    move, straight = self._move(forward), self._straight(sideways)
    return _upright_reward(physics) * (1 + 4 * move * straight) / 5

  def rollout_reward(self, qpos, qvel, sensordata, goal=None, command=None):
    """`get_reward` for batches of states, such as a planner's rollouts.

    Args:
      qpos: [..., nq] joint positions; the torso's pose is the free joint's (its first 7).
      qvel: [..., nv] joint velocities, with the same leading dimensions.
      sensordata: [..., nsensordata]; unused, since the reward reads world velocities from qvel.
      goal: Unused: walk tasks have none.
      command: [..., 2] each state's heading as `world_command()` gives it, for states of
        several episodes; None: this episode's.

    Returns:
      [...] rewards, equal (to rounding) to `get_reward` of a physics in each state.
    """
    del sensordata, goal
    forward, sideways = self.rollout_command_velocity(qpos, qvel, command=command)
    move, straight = self._move.batch(forward), self._straight.batch(sideways)
    upright = rollout_upright(qpos)
    reward = _upright.batch(upright) * (1 + 4 * move * straight) / 5
    if self._fall_cost:
      reward = np.where(upright < _FALLEN_UPRIGHT, -self._fall_cost, reward)
    return reward


class Goto(_AntTask):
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
    if goal is not None:
      _check_finite('goal', goal)
      goal = np.asarray(goal, dtype=np.float64)
      if goal.shape != (2,):
        raise ValueError(f'goal must be (x, y), got shape {goal.shape}.')
    _check_finite('goal_distance', goal_distance)
    if np.shape(goal_distance) != (2,):
      raise ValueError(f'goal_distance must be (min, max), got {goal_distance!r}.')
    low, high = goal_distance
    if not 0 <= low <= high:
      raise ValueError(f'goal_distance must satisfy 0 <= min <= max, got {goal_distance!r}.')
    _check_finite('goal_radius', goal_radius)
    if goal_radius <= 0:
      raise ValueError(f'goal_radius must be positive, got {goal_radius!r}.')
    self._fixed_goal = goal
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

  def command(self, physics):
    """The vector from the torso to the goal, in the torso's yaw frame."""
    return physics.egocentric(physics.goal_vector())

  def rollout_command(self, qpos, orientation, goal, command=None):
    del command  # The goal is the command.
    if goal is None:
      raise ValueError('Goto observations need the goal.')
    return to_yaw_frame(orientation, np.asarray(goal, np.float64) - qpos[..., :2])

  def command_velocity(self, physics):
    """Speed towards the goal, and across that direction."""
    x, y = physics.goal_vector()
    distance = math.hypot(x, y) or 1.0
    return physics.velocity_along(x / distance, y / distance)

  def rollout_command_velocity(self, qpos, qvel, goal=None, command=None):
    del command
    if goal is None:
      raise ValueError('Goto needs the goal.')
    goal = np.asarray(goal, np.float64)
    x, y = goal[..., 0] - qpos[..., 0], goal[..., 1] - qpos[..., 1]
    distance = np.hypot(x, y)
    distance = np.where(distance > 0, distance, 1.0)
    cos, sin = x / distance, y / distance
    vx, vy = qvel[..., 0], qvel[..., 1]
    return vx * cos + vy * sin, vy * cos - vx * sin

  def success(self, physics):
    """Whether the torso is within the goal radius (success when true at the episode's end)."""
    return physics.goal_distance() <= self._goal_radius

  def get_reward(self, physics):
    gx, gy = physics.goal_vector()
    distance = math.hypot(gx, gy)
    vx, vy = physics.horizontal_velocity()
    towards = (vx * gx + vy * gy) / max(distance, 1e-6)
    arrived = self._arrived(distance)
    shaped = (self._proximity(distance) + arrived * self._still(math.hypot(vx, vy)) +
              (1 - arrived) * self._approach(towards))
    return _upright_reward(physics) * shaped / 2

  def rollout_reward(self, qpos, qvel, sensordata, goal, command=None):
    """`get_reward` for batches of states, such as a planner's rollouts.

    Args:
      qpos: [..., nq] joint positions; the torso's pose is the free joint's (its first 7).
      qvel: [..., nv] joint velocities, with the same leading dimensions.
      sensordata: [..., nsensordata]; unused, since the reward reads world velocities from qvel.
      goal: [..., 2] goal (x, y), broadcast against the states. It is an argument because
        rollouts do not carry the mocap goal (mujoco's full physics state leaves it out).
      command: Unused: the goal is the command.

    Returns:
      [...] rewards, equal (to rounding) to `get_reward` of a physics in each state.
    """
    del sensordata, command
    if goal is None:
      raise ValueError('Goto rewards need the goal.')
    goal = np.asarray(goal, np.float64)
    # A free body's world position is its joint's position.
    gx, gy = goal[..., 0] - qpos[..., 0], goal[..., 1] - qpos[..., 1]
    distance = np.hypot(gx, gy)
    vx, vy = qvel[..., 0], qvel[..., 1]
    towards = (vx * gx + vy * gy) / np.maximum(distance, 1e-6)
    arrived = self._arrived.batch(distance)
    shaped = (self._proximity.batch(distance) + arrived * self._still.batch(np.hypot(vx, vy)) +
              (1 - arrived) * self._approach.batch(towards))
    return _upright.batch(rollout_upright(qpos)) * shaped / 2


class Joystick(_AntTask):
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
    if np.ndim(top_speed) != 0 or np.asarray(top_speed).dtype.kind not in 'iuf' or not (
        top_speed > 0):
      raise ValueError(f'top_speed must be a positive number, got {top_speed!r}.')
    _check_finite('fall_cost', fall_cost)
    if np.ndim(fall_cost) != 0 or fall_cost < 0:
      raise ValueError(f'fall_cost must be >= 0, got {fall_cost!r}.')
    if np.ndim(still_margin) != 0 or np.asarray(still_margin).dtype.kind not in 'iuf' or not (
        0 < still_margin < float('inf')):
      raise ValueError(f'still_margin must be a positive speed, got {still_margin!r}.')
    self._top_speed = float(top_speed)
    self._fall_cost = float(fall_cost)
    # The track term of a standing command: a gaussian of the horizontal speed.
    self._still_kernel = rewards.make_tolerance(margin=float(still_margin), value_at_margin=0.1,
                                                sigmoid='gaussian')
    self._arguments = dict(change_interval=change_interval, stand_probability=stand_probability,
                           full_speed_probability=full_speed_probability, push_speed=push_speed,
                           push_interval=push_interval)
    self._configure(**self._arguments)
    self._stages = _curriculum_stages(curriculum)
    for index in range(len(self._stages)):  # Every stage is checked now, not when it comes.
      self.set_stage(index)
    self.set_stage(0)
    self.set_command((0.0, 0.0))
    super().__init__(random=random)

  def _configure(self, change_interval, stand_probability, full_speed_probability, push_speed,
                 push_interval):
    """Checks and sets the command distribution and the pushes."""
    for name, value in (('change_interval', change_interval), ('push_interval', push_interval)):
      if np.ndim(value) != 0 or np.asarray(value).dtype.kind not in 'iuf' or not value > 0:
        raise ValueError(f'{name} must be a positive number, got {value!r}.')
    _check_finite('push_speed', push_speed)
    if np.ndim(push_speed) != 0 or push_speed < 0:
      raise ValueError(f'push_speed must be >= 0, got {push_speed!r}.')
    for name, value in (('stand_probability', stand_probability),
                        ('full_speed_probability', full_speed_probability)):
      _check_finite(name, value)
      if np.ndim(value) != 0 or not 0 <= value <= 1:
        raise ValueError(f'{name} must be a number in [0, 1], got {value!r}.')
    if stand_probability + full_speed_probability > 1:
      raise ValueError(f'stand_probability + full_speed_probability must be at most 1, got '
                       f'{stand_probability!r} + {full_speed_probability!r}.')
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
    _check_finite('velocity', velocity)
    velocity = np.array(velocity, np.float64)
    if velocity.shape != (2,):
      raise ValueError(f'velocity must be (vx, vy), got shape {velocity.shape}.')
    speed = math.hypot(*velocity)
    if speed > self._top_speed * (1 + 1e-9):
      raise ValueError(f'velocity must be at most top_speed={self._top_speed:g} m/s in size, '
                       f'got {speed:g}.')
    self._command = velocity
    self._scaled_command = velocity / self._top_speed
    self._speed = speed
    if speed:
      self._unit = tuple((velocity / speed).tolist())
      self._move = rewards.make_tolerance(bounds=(speed, speed), margin=speed, sigmoid='linear',
                                          value_at_margin=0)
      self._straight = rewards.make_tolerance(
          margin=max(_MIN_MARGIN, min(_DRIFT_MARGIN, speed)), value_at_margin=0.1,
          sigmoid='gaussian')
    else:
      self._still = self._still_kernel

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

  def command(self, physics):
    """The commanded velocity over `top_speed`, in the torso's yaw frame."""
    return physics.egocentric(self._scaled_command)

  def rollout_command(self, qpos, orientation, goal, command=None):
    del qpos, goal
    scaled = (self._scaled_command if command is None else
              np.asarray(command, np.float64) / self._top_speed)
    return to_yaw_frame(orientation, np.broadcast_to(scaled, orientation.shape[:-1] + (2,)))

  def _rollout_unit(self, command):
    """Whether each command moves, its speed (1 for a standing one) and its unit vector."""
    command = np.asarray(self._command if command is None else command, np.float64)
    speed = np.hypot(command[..., 0], command[..., 1])
    moving = speed > 0
    speed = np.where(moving, speed, 1.0)
    return moving, speed, command[..., 0] / speed, command[..., 1] / speed

  def command_velocity(self, physics):
    """Speed along the command and across it; for a standing command, 0 and the whole speed."""
    if not self._speed:
      return 0.0, math.hypot(*physics.horizontal_velocity())
    return physics.velocity_along(*self._unit)

  def rollout_command_velocity(self, qpos, qvel, goal=None, command=None):
    del qpos, goal
    moving, _, ux, uy = self._rollout_unit(command)
    vx, vy = qvel[..., 0], qvel[..., 1]
    along, across = vx * ux + vy * uy, vy * ux - vx * uy
    return np.where(moving, along, 0.0), np.where(moving, across, np.hypot(vx, vy))

  def get_reward(self, physics):
    if self._fall_cost and physics.has_fallen():
      return -self._fall_cost
    if self._speed:
      along, across = physics.velocity_along(*self._unit)
      track = self._move(along) * self._straight(across)
    else:
      track = self._still(math.hypot(*physics.horizontal_velocity()))
    return _upright_reward(physics) * (1 + 4 * track) / 5

  def rollout_reward(self, qpos, qvel, sensordata, goal=None, command=None):
    """`get_reward` for batches of states (see Walk's); `command` [..., 2] is each state's
    commanded velocity (`world_command()`), for states of several episodes; None: this one's."""
    del sensordata, goal
    # A standing command's kernels get a speed of 1, whose values np.where then drops.
    moving, speed, ux, uy = self._rollout_unit(command)
    vx, vy = qvel[..., 0], qvel[..., 1]
    move = rewards.batch_tolerance(vx * ux + vy * uy, bounds=(speed, speed), margin=speed,
                                   sigmoid='linear', value_at_margin=0)
    straight = rewards.batch_tolerance(
        vy * ux - vx * uy, margin=np.maximum(_MIN_MARGIN, np.minimum(_DRIFT_MARGIN, speed)),
        value_at_margin=0.1, sigmoid='gaussian')
    track = np.where(moving, move * straight, self._still_kernel.batch(np.hypot(vx, vy)))
    upright = rollout_upright(qpos)
    reward = _upright.batch(upright) * (1 + 4 * track) / 5
    if self._fall_cost:
      reward = np.where(upright < _FALLEN_UPRIGHT, -self._fall_cost, reward)
    return reward


def _curriculum_stages(curriculum):
  """The stages of a joystick `curriculum` (None, a name of CURRICULA, or stages), checked."""
  if curriculum is None:
    return ()
  if isinstance(curriculum, str):
    if curriculum not in CURRICULA:
      raise ValueError(f'Unknown curriculum {curriculum!r}; the named ones: {sorted(CURRICULA)}.')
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
    unknown = sorted(set(arguments) - set(_STAGE_ARGUMENTS))
    if unknown:
      raise ValueError(f'The curriculum stage at step {start} sets {unknown}; a stage sets only '
                       f'{list(_STAGE_ARGUMENTS)}.')
  return tuple((int(start), arguments) for start, arguments in stages)


def curriculum_stage(curriculum, steps):
  """The index of the stage of `curriculum` (as the joystick takes it) that a run is on after
  `steps` control steps: the last one that has started; 0 without a curriculum."""
  stages = _curriculum_stages(curriculum)
  return max([i for i, (start, _) in enumerate(stages) if start <= steps], default=0)


def rollout_fallen(qpos):
  """`Physics.has_fallen` for batches of qpos [..., nq]: the torso's z-axis below the horizon."""
  return rollout_upright(qpos) < _FALLEN_UPRIGHT
