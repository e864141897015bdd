"""The locogen Ant as a composer walker, for dm_control.locomotion's arenas and tasks.

  from dm_control import composer
  from dm_control.locomotion.arenas import floors
  from dm_control.locomotion.tasks import go_to_target
  from locogen_suite import walkers

  task = go_to_target.GoToTarget(walker=walkers.Ant(), arena=floors.Floor())
  env = composer.Environment(task)

`Ant` is xml/ant.xml, the robot that the suite's locogen_ant tasks also use, following
dm_control's own `locomotion.walkers` (legacy_base.Walker): the arena that attaches it gives it its
free joint, and its names take the walker's name as a prefix ('walker/torso').

A policy trained on the suite's tasks reads the suite's observation keys. `suite_observation`
makes them from an Ant's composer observables, and `SuitePolicy` runs such a policy on composer
time steps:

  suite key               walker observable       what it is
  joint_angles            joints_pos              the 8 hinge angles, in actuator order
  joint_velocities        joints_vel              their velocities
  torso_height            body_height             the torso's world z (the height above a floor
                                                  at z = 0, as in floors.Floor and the corridors)
  torso_orientation       orientation             the torso's xmat (torso to world), row-major
  torso_velocity          sensors_velocimeter     linear velocity, torso frame
  torso_angular_velocity  sensors_gyro            angular velocity, torso frame

The `command` of the suite's tasks has no composer counterpart: a task that needs one adds it.
Policies also expect the suite's rates (a 0.05 s control step of five 0.01 s physics steps), which
dm_control's tasks take as `physics_timestep=0.01, control_timestep=0.05`. The suite's contacts are
MuJoCo's defaults (pyramidal friction cones, no noslip), where composer arenas use elliptic cones
and 5 noslip iterations: the walk primitives walk under both, but fall sooner under composer's.
`arena.mjcf_model.option.cone = 'pyramidal'` and `arena.mjcf_model.option.noslip_iterations = 0`
give the suite's.
"""

import collections

from dm_control import composer
from dm_control import mjcf
from dm_control.locomotion.walkers import base
from dm_control.locomotion.walkers import legacy_base
import numpy as np

import locogen_suite

# The suite's observation key -> the walker observable it is read from (see the module docstring).
SUITE_OBSERVABLES = collections.OrderedDict([
    ('joint_angles', 'joints_pos'),
    ('joint_velocities', 'joints_vel'),
    ('torso_height', 'body_height'),
    ('torso_orientation', 'orientation'),
    ('torso_velocity', 'sensors_velocimeter'),
    ('torso_angular_velocity', 'sensors_gyro'),
])

_LEGS = ('front_left', 'front_right', 'back_left', 'back_right')
# The torso's height in the upright pose, as the suite's tasks start: no leg pose then touches a
# floor at z = 0.
_START_HEIGHT = 0.75


class Ant(legacy_base.Walker):
  """The locogen Ant (xml/ant.xml) as a dm_control.locomotion walker."""

  def _build(self, name='walker', initializer=None):
    """Builds an Ant walker.

    Args:
      name: The walker's name: the prefix of its elements and observations ('walker/joints_pos').
      initializer: An optional `WalkerInitializer`, or several; by default the walker starts in
        `upright_pose`.
    """
    super()._build(initializer=initializer)
    self._mjcf_root = mjcf.from_path(locogen_suite.model_path('ant'))
    if name:
      self._mjcf_root.model = name
    # In front of the torso sphere (radius 0.25 m), looking along the torso's x-axis: the
    # direction the suite calls forward.
    self.root_body.add('camera', name='egocentric', pos=(0.3, 0, 0), xyaxes=(0, -1, 0, 0, 0, 1),
                       fovy=80)
    self._prev_action = np.zeros(self.action_spec.shape, self.action_spec.dtype)

  def _build_observables(self):
    return AntObservables(self)

  def initialize_episode(self, physics, random_state):
    self._prev_action[:] = 0

  def apply_action(self, physics, action, random_state):
    super().apply_action(physics, action, random_state)
    self._prev_action[:] = action

  @property
  def mjcf_model(self):
    return self._mjcf_root

  @property
  def upright_pose(self):
    """Every joint at the middle of its range (hips straight, ankles half bent), 0.75 m up.

    The joint positions that MuJoCo takes by default (all 0) put the ankles outside their range.
    """
    ranges = np.array([joint.range for joint in self.observable_joints], np.float64)  # Radians.
    return base.WalkerPose(qpos=ranges.mean(axis=1), xpos=(0, 0, _START_HEIGHT))

  @composer.cached_property
  def actuators(self):
    return tuple(self._mjcf_root.find_all('actuator'))

  @composer.cached_property
  def root_body(self):
    return self._mjcf_root.find('body', 'torso')

  @composer.cached_property
  def bodies(self):
    return tuple(self._mjcf_root.find_all('body'))

  @composer.cached_property
  def observable_joints(self):
    # In actuator order, which is the order of the suite's joint_angles.
    return tuple(actuator.joint for actuator in self.actuators)

  @composer.cached_property
  def end_effectors(self):
    return tuple(self._mjcf_root.find('body', f'{leg}_shin') for leg in _LEGS)

  @composer.cached_property
  def ground_contact_geoms(self):
    return tuple(self._mjcf_root.find('geom', f'{leg}_shin') for leg in _LEGS)

  @composer.cached_property
  def egocentric_camera(self):
    return self._mjcf_root.find('camera', 'egocentric')

  def aliveness(self, physics):
    """0 upright, falling to -1 upside down: the world z-component of the torso's z-axis."""
    return (physics.bind(self.root_body).xmat[-1] - 1.0) / 2.0

  @property
  def prev_action(self):
    return self._prev_action


class AntObservables(legacy_base.WalkerObservables):
  """The Ant's observables. Tasks enable `proprioception` and `kinematic_sensors`, which hold
  everything `suite_observation` reads."""

  @property
  def proprioception(self):
    return ([self.joints_pos, self.joints_vel, self.body_height, self.orientation,
             self.end_effectors_pos, self.world_zaxis] +
            self._collect_from_attachments('proprioception'))

  @property
  def kinematic_sensors(self):
    # The Ant has a velocimeter and a gyro, and no accelerometer.
    return ([self.sensors_velocimeter, self.sensors_gyro] +
            self._collect_from_attachments('kinematic_sensors'))

  @property
  def dynamic_sensors(self):
    # It has no force, torque or touch sensors.
    return self._collect_from_attachments('dynamic_sensors')


def suite_observation(observation, walker_name='walker'):
  """Returns the suite's proprioceptive observations of an Ant from its composer observation.

  Args:
    observation: A composer time step's observation, with the observables of
      `SUITE_OBSERVABLES` enabled (dm_control's locomotion tasks enable them).
    walker_name: The walker's name, which prefixes its observation keys.

  Returns:
    An OrderedDict with the suite's keys and shapes (torso_height has shape (1,)).
  """
  return collections.OrderedDict(
      (key, np.ravel(np.asarray(observation[f'{walker_name}/{name}'], np.float64)))
      for key, name in SUITE_OBSERVABLES.items())


class SuitePolicy:
  """Runs a policy made for the suite's tasks, `policy(time_step) -> action`, in a composer
  environment of an Ant: each time step's observation becomes `suite_observation`'s."""

  def __init__(self, policy, walker_name='walker'):
    self.policy = policy
    self.walker_name = walker_name

  def __call__(self, time_step):
    observation = suite_observation(time_step.observation, self.walker_name)
    return self.policy(time_step._replace(observation=observation))
