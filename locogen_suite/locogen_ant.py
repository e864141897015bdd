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
import math

from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
import mujoco as mj
import numpy as np

from locogen_suite import ant_model
from locogen_suite import rewards
from locogen_suite import start_states as start_state_pools
from locogen_suite import task_arguments as arguments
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


SUITE = containers.TaggedTasks()

# The model, as dm_control's suite domains give theirs (xml/locogen_ant.xml is it written out).
get_model_and_assets = ant_model.get_model_and_assets
model_assets = ant_model.model_assets


def _environment(task, goal, time_limit, environment_kwargs):
  arguments.check_time_limit(time_limit)
  xml, assets = get_model_and_assets(goal=goal)
  # Each environment gets its own copy of a model compiled once per process: a batch of 256
  # environments is made in a fraction of a second instead of 40 compilations' worth.
  physics = Physics.from_model(ant_model.compiled(xml, tuple(sorted(assets.items()))).copy())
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


def _along(vx, vy, cos, sin):
  """The velocity (vx, vy) along the unit vector (cos, sin) and across it (left positive)."""
  return vx * cos + vy * sin, vy * cos - vx * sin


class _AntTask(base.Task):
  """What every Ant task shares: start pose, proprioception, action checks and termination.

  `COMMAND` says what the `command` observation holds: 'heading' (the unit vector of a heading)
  or 'goal' (the vector to the goal). Agents read it, and `fixed_heading` and `goal_radius`,
  instead of keeping their own copies of these facts.

  A task's reward, command velocity and command are written once, as `reward`,
  `along_command` and `command_vector`: functions of the torso's world velocity (vx, vy), its
  uprightness and the task's inputs (the heading, the vector to the goal, the commanded
  velocity), which are floats for one state and arrays for a batch. `get_reward`, `command` and
  `command_velocity` call them on a physics' state; the `rollout_*` methods on batches of states
  (qpos, qvel with leading batch axes, and each state's goal or command), such as a planner's
  rollouts or a MuJoCo batch of environments.
  """

  COMMAND = None
  fixed_heading = None  # The world heading of a task that walks along one, else None.
  goal_radius = None  # The success radius of a task with a goal, else None.
  changes_command = False  # Whether after_step may change the command mid-episode.
  _fall_cost = 0.0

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

  # The task's inputs: the arguments of `reward`, `along_command` and `command_vector` after the
  # torso's. The walk and joystick tasks' are functions of their world command, which the task
  # keeps for one state and a batch gives per state.

  def _inputs(self, physics):
    """This episode's inputs, in the physics' state: floats."""
    del physics
    return self._own_inputs

  def _rollout_inputs(self, qpos, goal, command):
    """The inputs of states of `qpos` [..., nq], with their goals or commands (see
    `rollout_observation`)."""
    del qpos, goal
    command = np.asarray(self.world_command() if command is None else command, np.float64)
    return self._command_inputs(command[..., 0], command[..., 1])

  def _set_world_command(self, x, y):
    self._own_inputs = self._command_inputs(x, y)

  def _command_inputs(self, x, y):
    """The inputs of the world command (x, y): floats or arrays."""
    raise NotImplementedError

  def reward(self, vx, vy, upright, *inputs):
    """The reward of states whose torso moves at (vx, vy) (world frame, m/s) with `upright`
    (the world z-component of its z-axis), given the task's inputs: floats or arrays."""
    raise NotImplementedError

  def along_command(self, vx, vy, *inputs):
    """The torso's horizontal speed along the command and across it (m/s), as `reward`'s."""
    raise NotImplementedError

  def command_vector(self, *inputs):
    """The world-plane vector (x, y) that the `command` observation turns into the yaw frame."""
    raise NotImplementedError

  def get_reward(self, physics):
    vx, vy = physics.horizontal_velocity()
    return self.reward(vx, vy, float(physics.torso_upright()), *self._inputs(physics))

  def rollout_reward(self, qpos, qvel, sensordata=None, goal=None, command=None):
    """`get_reward` for batches of states, such as a planner's rollouts.

    Args:
      qpos, qvel, goal, command: as `rollout_observation`'s.
      sensordata: [..., nsensordata]; unused, since the reward reads world velocities from qvel.

    Returns:
      [...] rewards, equal (to rounding) to `get_reward` of a physics in each state.
    """
    del sensordata
    return self.reward(qvel[..., 0], qvel[..., 1], rollout_upright(qpos),
                       *self._rollout_inputs(qpos, goal, command))

  def command_velocity(self, physics):
    """Returns the torso's horizontal speed along the command and across it (m/s)."""
    vx, vy = physics.horizontal_velocity()
    return self.along_command(vx, vy, *self._inputs(physics))

  def rollout_command_velocity(self, qpos, qvel, goal=None, command=None):
    """`command_velocity` for batches of states (arguments as `rollout_observation`'s): two
    [...] arrays, along the command and across it."""
    return self.along_command(qvel[..., 0], qvel[..., 1],
                              *self._rollout_inputs(qpos, goal, command))

  def command(self, physics):
    return physics.egocentric(self.command_vector(*self._inputs(physics)))

  def rollout_command(self, qpos, orientation, goal, command=None):
    vector = np.stack(np.broadcast_arrays(
        *self.command_vector(*self._rollout_inputs(qpos, goal, command))), -1)
    return to_yaw_frame(orientation, np.broadcast_to(vector, orientation.shape[:-1] + (2,)))

  def world_command(self):
    """This episode's command as the `rollout_*` methods' `command` takes it (None: the goal's)."""
    return None

  def _fallen(self, upright, reward):
    """-fall_cost where the torso has tipped past horizontal, else `reward`."""
    return rewards.functions(upright).where(upright < _FALLEN_UPRIGHT, -self._fall_cost, reward)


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
      base.Task.initialize_episode(self, physics)  # Not _AntTask's: that draws the rest pose.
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
    return _along(vx, vy, cos, sin)

  def reward(self, vx, vy, upright, cos, sin):
    """The reward (see the class) of walking at (vx, vy) along the heading (cos, sin)."""
    forward, sideways = _along(vx, vy, cos, sin)
    move, straight = self._move(forward), self._straight(sideways)
    reward = _upright(upright) * (1 + 4 * move * straight) / 5
    return self._fallen(upright, reward) if self._fall_cost else reward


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
    return _along(vx, vy, gx / distance, gy / distance)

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
    self._stages = arguments.curriculum_stages(curriculum, CURRICULA, _STAGE_ARGUMENTS)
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
    along, across = _along(vx, vy, ux, uy)
    return xp.where(moving, along, 0.0), xp.where(moving, across, xp.hypot(vx, vy))

  def reward(self, vx, vy, upright, x, y, moving, speed, ux, uy, drift):
    """The reward (see the class) of moving at (vx, vy) under the command (x, y)."""
    del x, y
    xp = rewards.functions(vx)
    along, across = _along(vx, vy, ux, uy)
    move = rewards.linear(along, (speed, speed), speed, value_at_margin=0.0)
    straight = rewards.gaussian(across, (0.0, 0.0), drift, value_at_margin=0.1)
    track = xp.where(moving, move * straight, self._still(xp.hypot(vx, vy)))
    reward = _upright(upright) * (1 + 4 * track) / 5
    return self._fallen(upright, reward) if self._fall_cost else reward


def curriculum_stage(curriculum, steps):
  """The index of the stage of `curriculum` (as the joystick takes it) that a run is on after
  `steps` control steps: the last one that has started; 0 without a curriculum."""
  stages = arguments.curriculum_stages(curriculum, CURRICULA, _STAGE_ARGUMENTS)
  return max([i for i, (start, _) in enumerate(stages) if start <= steps], default=0)


def rollout_fallen(qpos):
  """`Physics.has_fallen` for batches of qpos [..., nq]: the torso's z-axis below the horizon."""
  return rollout_upright(qpos) < _FALLEN_UPRIGHT
