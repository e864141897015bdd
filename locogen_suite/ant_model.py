"""The Locogen Ant's model: the robot (xml/ant.xml) put into the arena (xml/locogen_arena.xml),
the compiled model that every environment of a process copies, and the `Physics` that names the
quantities the tasks talk about."""

import collections
import functools
import importlib.resources
import math

from dm_control import mujoco
from dm_control.utils import xml_tools
from lxml import etree
import mujoco as mj
import numpy as np

from locogen_suite import terrain as terrain_lib
from locogen_suite.frames import rollout_orientation, to_yaw_frame

NUM_JOINTS = 8
FREEJOINT_QPOS = 7
FREEJOINT_QVEL = 6
# The torso's z-axis pointing below the horizon is a fall: the Ant cannot right itself.
FALLEN_UPRIGHT = 0.0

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


def _model_file(*path):
  return importlib.resources.files(_MODELS).joinpath(*path).read_bytes()


def get_model_and_assets(goal=True, terrain=terrain_lib.FLAT):
  """Returns the model XML string and the dict of assets.

  The model is assembled from the robot (xml/ant.xml) and the arena (xml/locogen_arena.xml): the
  robot's root body takes the place of the arena's `robot` body, with that body's position and
  cameras, and gains a free joint. The robot's defaults, actuators and sensors
  join the arena's, in the order the suite's model has always had, and its compiler settings
  (angles in radians) apply to both, so the result is the same model as before the robot had a
  file of its own. xml/locogen_ant.xml is this model written out.

  Args:
    goal: Whether to keep the goal marker. Walk tasks drop it, so that it neither shows nor costs.
    terrain: A `terrain.Terrain`: its heightfield and boxes join the arena (none for the flat
      default, whose model is the one written out).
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
  terrain_lib.add_to_model(arena, terrain)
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
def compiled(xml, assets):
  """The model of `xml` with `assets` ((name, bytes) pairs); keyed by their contents."""
  return mujoco.wrapper.MjModel.from_xml_string(xml, dict(assets))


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
    return self._qpos[FREEJOINT_QPOS:].copy()

  def joint_velocities(self):
    """Returns the 8 hinge velocities (radians/s), in the order of `joint_angles`."""
    return self._qvel[FREEJOINT_QVEL:].copy()

  def proprioception(self):
    """Returns the observations every Ant task shares, in their order."""
    obs = collections.OrderedDict()
    obs['joint_angles'] = self.joint_angles()
    obs['joint_velocities'] = self.joint_velocities()
    obs['torso_height'] = self.torso_height()
    obs['torso_orientation'] = self.torso_orientation()
    obs['torso_velocity'] = self.torso_local_velocity()
    obs['torso_angular_velocity'] = self.torso_local_angular_velocity()
    return obs

  def has_fallen(self):
    """Returns True once the torso has tipped past horizontal."""
    return self._torso_xmat[8] < FALLEN_UPRIGHT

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


def rollout_proprioception(qpos, qvel):
  """`Physics.proprioception` for batches of states, and their torso orientations.

  Args:
    qpos: [..., nq] joint positions; the torso's pose is the free joint's (its first 7).
    qvel: [..., nv] joint velocities, with the same leading dimensions.

  Returns:
    An OrderedDict of [..., size] arrays, and the orientations [..., 9]. The two velocity sensors
    sit at the torso's origin, in its frame, so they are the free joint's velocities in that
    frame; they are read from qvel, not from a rollout's sensordata, which MuJoCo records before
    each step's integration.
  """
  orientation = rollout_orientation(qpos)
  rotation = orientation.reshape(*orientation.shape[:-1], 3, 3)
  obs = collections.OrderedDict()
  obs['joint_angles'] = qpos[..., FREEJOINT_QPOS:]
  obs['joint_velocities'] = qvel[..., FREEJOINT_QVEL:]
  obs['torso_height'] = qpos[..., 2:3]
  obs['torso_orientation'] = orientation
  # A free joint's linear velocity is in the world frame, its angular velocity in the body's.
  obs['torso_velocity'] = np.einsum('...ji,...j->...i', rotation, qvel[..., :3])
  obs['torso_angular_velocity'] = qvel[..., 3:6]
  return obs, orientation
