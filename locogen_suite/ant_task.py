"""What every Locogen Ant task shares (`AntTask`): start pose, proprioception, action checks,
termination, and the one-state and batched entry points to the task's reward, command and command
velocity, which each task writes once over floats or arrays."""

from dm_control.suite import base
import numpy as np

from locogen_suite import ant_model
from locogen_suite import rewards
from locogen_suite import task_arguments as arguments
from locogen_suite import terrain as terrain_lib
from locogen_suite.frames import rollout_upright, to_yaw_frame

_INIT_HEIGHT = 0.75  # High enough that no leg pose touches the floor.


def along(vx, vy, cos, sin):
  """The velocity (vx, vy) along the unit vector (cos, sin) and across it (left positive)."""
  return vx * cos + vy * sin, vy * cos - vx * sin


class AntTask(base.Task):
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
  terrain = terrain_lib.FLAT  # What the ground is (set by `set_terrain`); the plane by default.
  ground = None  # This episode's `terrain.Ground`, where the terrain is not the flat default.

  def set_terrain(self, terrain):
    """Puts the task on `terrain` (a `terrain.Terrain`); its environment's model must have it."""
    if not isinstance(terrain, terrain_lib.Terrain):
      raise ValueError(f'terrain must be a terrain.Terrain, got {terrain!r}.')
    self.terrain = terrain

  def draw_terrain(self, physics):
    """Draws this episode's ground, before the start pose (nothing at all on the flat default,
    so that a seed's episodes there are what they always were)."""
    if self.terrain == terrain_lib.FLAT:
      return
    goal = physics.goal_position() if self.COMMAND == 'goal' else None
    self._ground(physics).draw(physics, self.random, goal, self.goal_radius or 0.0)

  def _ground(self, physics):
    """The `terrain.Ground` of the physics' model (made on first use: before the first episode,
    the flat start and no boxes)."""
    if self.ground is None or self.ground.model is not physics.model.ptr:
      self.ground = terrain_lib.Ground(self.terrain, physics)
    return self.ground

  def initialize_episode(self, physics):
    """Draws the ground, then starts upright above the origin at a random yaw, with every joint
    at a random angle."""
    self.draw_terrain(physics)
    yaw = self.random.uniform(-np.pi, np.pi)
    qpos = physics.data.qpos
    qpos[:3] = 0.0, 0.0, _INIT_HEIGHT
    qpos[3:7] = np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)
    lower, upper = physics.model.jnt_range[1:].T
    qpos[ant_model.FREEJOINT_QPOS:] = self.random.uniform(lower, upper)
    physics.data.qvel[:] = 0.1 * self.random.randn(physics.model.nv)
    super().initialize_episode(physics)

  def before_step(self, action, physics):
    """Checks the action, then applies it clipped to the actuators' range (+-1)."""
    physics.set_clipped_control(arguments.checked_action(action, ant_model.NUM_JOINTS))

  def get_termination(self, physics):
    """Ends the episode (discount 0) when the Ant falls over or the simulation diverges."""
    if physics.has_fallen() or physics.diverged():
      return 0.0
    return None

  def get_observation(self, physics):
    """Returns the proprioceptive observations shared by all tasks, plus this task's command."""
    obs = physics.proprioception()
    obs['command'] = self.command(physics)
    if self.terrain.height_scan:
      obs['height_scan'] = self._ground(physics).scan(physics.torso_position(),
                                                      physics.torso_orientation())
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
      in each state (see `ant_model.rollout_proprioception`).
    """
    obs, orientation = ant_model.rollout_proprioception(qpos, qvel)
    obs['command'] = self.rollout_command(qpos, orientation, goal, command)
    if self.terrain.height_scan:  # On this episode's ground.
      if self.ground is None:
        raise ValueError('The height scan reads the episode\'s ground: reset the environment '
                         'before scanning batches of its states.')
      obs['height_scan'] = self.ground.scan(qpos[..., :3], orientation)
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
    return rewards.functions(upright).where(upright < ant_model.FALLEN_UPRIGHT, -self._fall_cost, reward)
