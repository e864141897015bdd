"""Ground other than the flat plane, for the Ant tasks: a rough heightfield and boxes to walk around.

A `Terrain` says what a task's ground is (its `roughness` in metres, its number of `obstacles`,
and whether the task observes a `height_scan`); `add_to_model` puts it into the model, and a
`Ground` draws it afresh every episode from the task's `random` and answers where the ground is.

Rough ground is a heightfield over a 32 m x 32 m square around the origin. Its heights are drawn
at points 0.5 m apart, uniform within +-roughness/2 of the plane, and joined smoothly
(smoothstep between neighbours); within 1 m of the origin, where every episode starts, the ground
is flat at z = 0, and it blends into the drawn heights by 2 m. Beyond the square the plane lies at
the heightfield's lowest level (-roughness/2). With a `min_roughness` below `roughness`, each
episode's ground is drawn at a roughness uniform between the two (the same heights, scaled about
z = 0): rough ground of every level, in one model, for training.

Obstacles are boxes 1 m x 1 m, 0.8 m tall, each at its own drawn yaw, that the Ant cannot step
over. The first stands across the straight line from the start to the goal; the rest are drawn
around that line. Every box keeps clear of the start and the goal, and any two leave a gap of at
least 2 m between them, wider than the Ant, so the goal can always be reached.
"""

import dataclasses
import functools
import math

import numpy as np

# The heightfield: a square of this half-width (m), sampled this many points a side.
HALF_WIDTH = 16.0
_POINTS = 257  # 0.125 m between samples: the Ant's feet are capsules of radius 0.08 m.
_BUMP_SPACING = 0.5  # Metres between the drawn heights, about the length of a shin.
_FLAT_RADIUS = 1.0  # The start is flat within this radius of the origin ...
_BLEND_RADIUS = 2.0  # ... and fully rough from this one.
_BASE_DEPTH = 0.1  # How far the heightfield's solid reaches below its lowest point (m).
MAX_ROUGHNESS = 1.0  # More than the Ant's legs reach: a wall, not rough ground.

# The boxes: half-sizes (m), and the clearances every draw keeps.
BOX_HALF_SIZE = (0.5, 0.5, 0.4)
_BOX_REACH = math.hypot(*BOX_HALF_SIZE[:2])  # From a box's centre to its corners, at any yaw.
_START_CLEARANCE = 1.2  # From the torso's start to the nearest point of a box, at least (m).
_GOAL_CLEARANCE = 0.8  # From the goal disc's edge to a box, at least (m).
_GAP = 2.0  # Between any two boxes, at least (m): the Ant spans about 1.6 m.
_SPREAD = 3.0  # Boxes after the first are drawn within this distance across the line (m).
_TRIES = 200  # Draws of one box before it is put out of the way.
MAX_OBSTACLES = 8

# The height scan: a square grid in the torso's yaw frame, centred under the torso.
SCAN_POINTS = 7  # A side: 49 heights.
SCAN_SPACING = 0.3  # Metres between neighbours: the grid spans +-0.9 m, the legs' reach.
SCAN_OFFSETS = (np.arange(SCAN_POINTS) - (SCAN_POINTS - 1) / 2) * SCAN_SPACING


@dataclasses.dataclass(frozen=True)
class Terrain:
  """What a task's ground is. The default is the flat plane of every task before terrain."""
  roughness: float = 0.0  # Metres from the lowest to the highest drawn height; 0: flat.
  obstacles: int = 0  # Boxes between the start and the goal (goto tasks).
  height_scan: bool = False  # Whether the task observes `height_scan`.
  min_roughness: float = None  # Each episode's roughness is uniform in [this, roughness].

  def __post_init__(self):
    roughness, obstacles = self.roughness, self.obstacles
    if self.min_roughness is None:
      object.__setattr__(self, 'min_roughness', roughness)
    for name in ('roughness', 'min_roughness'):
      value = getattr(self, name)
      if (isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer))
          or not 0 <= value <= MAX_ROUGHNESS):
        raise ValueError(f'{name} must be a number of metres in [0, {MAX_ROUGHNESS:g}], got '
                         f'{value!r}.')
    if self.min_roughness > roughness:
      raise ValueError(f'min_roughness must be at most roughness ({roughness!r}), got '
                       f'{self.min_roughness!r}.')
    if (isinstance(obstacles, bool) or not isinstance(obstacles, (int, np.integer))
        or not 0 <= obstacles <= MAX_OBSTACLES):
      raise ValueError(f'obstacles must be a whole number in [0, {MAX_OBSTACLES}], got '
                       f'{obstacles!r}.')
    if not isinstance(self.height_scan, (bool, np.bool_)):
      raise ValueError(f'height_scan must be True or False, got {self.height_scan!r}.')
    object.__setattr__(self, 'roughness', float(roughness))
    object.__setattr__(self, 'min_roughness', float(self.min_roughness))
    object.__setattr__(self, 'obstacles', int(obstacles))
    object.__setattr__(self, 'height_scan', bool(self.height_scan))


FLAT = Terrain()


def add_to_model(arena, terrain):
  """Adds `terrain`'s heightfield and boxes to the arena's MJCF tree (an lxml element)."""
  from lxml import etree  # pylint: disable=g-import-not-at-top
  worldbody = arena.find('worldbody')
  floor = next(g for g in worldbody.iterfind('geom') if g.get('name') == 'floor')
  if terrain.roughness:
    asset = arena.find('asset')
    if asset is None:
      asset = etree.Element('asset')
      worldbody.addprevious(asset)
    low = -terrain.roughness / 2
    asset.append(etree.Element('hfield', name='terrain', nrow=str(_POINTS), ncol=str(_POINTS),
                               size=f'{HALF_WIDTH:g} {HALF_WIDTH:g} {terrain.roughness:g} '
                                    f'{_BASE_DEPTH:g}'))
    # Heights of 0.5 (the flat start) are at z = 0; the plane lies under the lowest point.
    floor.addnext(etree.Element('geom', name='terrain', type='hfield', hfield='terrain',
                                pos=f'0 0 {low:g}', material='grid', contype='1',
                                conaffinity='1', condim='3'))
    floor.set('pos', f'0 0 {low:g}')
  anchor = worldbody.find('geom[@name="terrain"]')
  anchor = floor if anchor is None else anchor
  size = ' '.join(f'{s:g}' for s in BOX_HALF_SIZE)
  for index in reversed(range(terrain.obstacles)):
    anchor.addnext(etree.Element('geom', name=f'obstacle_{index}', type='box', size=size,
                                 pos=f'0 0 {-10 - index:g}', material='decoration',
                                 contype='1', conaffinity='1', condim='3'))


@functools.lru_cache(maxsize=None)
def _smoothstep_weights(points, coarse):
  """[points, coarse] weights that join `coarse` heights smoothly at `points` samples between
  the first and the last."""
  position = np.linspace(0, coarse - 1, points)
  left = np.minimum(np.floor(position).astype(int), coarse - 2)
  t = position - left
  s = t * t * (3 - 2 * t)
  weights = np.zeros((points, coarse))
  weights[np.arange(points), left] = 1 - s
  weights[np.arange(points), left + 1] = s
  return weights


@functools.lru_cache(maxsize=None)
def _flat_start_mask(points):
  """[points, points]: 0 within _FLAT_RADIUS of the origin, 1 beyond _BLEND_RADIUS."""
  axis = np.linspace(-HALF_WIDTH, HALF_WIDTH, points)
  radius = np.hypot(axis[None, :], axis[:, None])
  t = np.clip((radius - _FLAT_RADIUS) / (_BLEND_RADIUS - _FLAT_RADIUS), 0, 1)
  return t * t * (3 - 2 * t)


def draw_heights(random, points=_POINTS, scale=1.0):
  """A heightfield's data [points, points] in [0, 1] (row: y, column: x), 0.5 at the start;
  `scale` (in [0, 1]) shrinks it about 0.5."""
  coarse = int(round(2 * HALF_WIDTH / _BUMP_SPACING)) + 1
  bumps = random.uniform(0.0, 1.0, (coarse, coarse))
  weights = _smoothstep_weights(points, coarse)
  smooth = weights @ bumps @ weights.T
  return 0.5 + (scale * _flat_start_mask(points)) * (smooth - 0.5)


def _clear_of(centre, start, goal, goal_radius, boxes):
  if np.hypot(*(centre - start)) < _START_CLEARANCE + _BOX_REACH:
    return False
  if goal is not None and np.hypot(*(centre - goal)) < goal_radius + _GOAL_CLEARANCE + _BOX_REACH:
    return False
  return all(np.hypot(*(centre - other)) >= 2 * _BOX_REACH + _GAP for other in boxes)


def draw_boxes(random, count, start, goal, goal_radius):
  """Box centres [count, 2] and yaws [count], drawn as the module says.

  The first box stands on the straight line from `start` to `goal` (within 0.3 m of it,
  uniformly along the stretch that its clearances leave: goals 4 m away or more leave room);
  the others are drawn uniformly within _SPREAD metres across that line, from a fifth of its
  length behind the start to a fifth beyond the goal. A box that finds no room in _TRIES draws
  is put 30 m behind the start, out of the way.
  """
  start, goal = np.asarray(start, float), np.asarray(goal, float)
  line = goal - start
  length = max(np.hypot(*line), 1e-9)
  along, across = line / length, np.array([-line[1], line[0]]) / length
  centres = []
  # The first box's centre lies this far along the line, at least and at most.
  nearest, farthest = _START_CLEARANCE + _BOX_REACH, length - (goal_radius + _GOAL_CLEARANCE +
                                                              _BOX_REACH)
  for index in range(count):
    for _ in range(_TRIES):
      if index == 0 and nearest <= farthest:
        point = (start + random.uniform(nearest, farthest) * along +
                 random.uniform(-0.3, 0.3) * across)
      else:
        point = (start + random.uniform(-0.2, 1.2) * line +
                 random.uniform(-_SPREAD, _SPREAD) * across)
      if _clear_of(point, start, goal, goal_radius, centres):
        break
    else:
      point = start - (30.0 + 3 * index) * along
    centres.append(point)
  yaws = random.uniform(-np.pi, np.pi, count)
  return np.reshape(centres, (count, 2)), yaws


class Ground:
  """One environment's terrain: drawn into its model every episode, and looked up.

  It writes each draw into the model's heightfield and box poses, so the physics (and a
  planner's rollouts, which share the model) step on what was drawn, and keeps its own copy of
  what it drew (a pickled task and its pickled model then still agree).
  """

  def __init__(self, terrain, physics):
    self.terrain = terrain
    model = physics.model
    self.model = model.ptr  # Which model it draws into.
    if terrain.roughness:
      self._field = model.name2id('terrain', 'hfield')
      self._points = int(model.hfield_nrow[self._field])
      self._low = float(model.geom_pos[model.name2id('terrain', 'geom'), 2])
      self._write_heights(physics, np.full((self._points, self._points), 0.5, np.float32))
    self._box_ids = [model.name2id(f'obstacle_{i}', 'geom') for i in range(terrain.obstacles)]
    # The compiler marks a box built at the world's orientation as sharing it, and MuJoCo then
    # never reads its geom_quat: every box gets a frame of its own.
    model.geom_sameframe[self._box_ids] = 0  # mjSAMEFRAME_NONE
    self.box_centres = np.zeros((0, 2))  # None drawn yet: they wait under the floor.
    self.box_yaws = np.zeros(0)

  def _write_heights(self, physics, heights):
    # MuJoCo keeps heights in float32: the copy holds what the model holds.
    self._heights = heights.astype(np.float32)
    address = physics.model.hfield_adr[self._field]
    physics.model.hfield_data[address:address + self._points ** 2] = self._heights.ravel()
    _upload_heightfield(physics, self._field)

  def draw(self, physics, random, goal=None, goal_radius=0.0):
    """Draws this episode's heights, then its boxes (around the line to `goal`, if any)."""
    model = physics.model
    if self.terrain.roughness:
      terrain = self.terrain
      scale = 1.0
      if terrain.min_roughness < terrain.roughness:  # Else nothing more is drawn.
        scale = random.uniform(terrain.min_roughness, terrain.roughness) / terrain.roughness
      self._write_heights(physics, draw_heights(random, self._points, scale))
    if self._box_ids:
      if goal is None:
        raise ValueError('Obstacles are drawn between the start and a goal; use a goto task.')
      self.box_centres, self.box_yaws = draw_boxes(random, len(self._box_ids), (0.0, 0.0), goal,
                                                   goal_radius)
      for index, (centre, yaw) in zip(self._box_ids, zip(self.box_centres, self.box_yaws)):
        model.geom_pos[index] = centre[0], centre[1], BOX_HALF_SIZE[2]
        model.geom_quat[index] = math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)

  def height(self, xy):
    """The ground's height (world z, m) under the points `xy` [..., 2]: the heightfield's
    surface (MuJoCo's two triangles per cell), or a box's top where one stands."""
    xy = np.asarray(xy, np.float64)
    x, y = xy[..., 0], xy[..., 1]
    if self.terrain.roughness:
      last = self._points - 1
      scale = last / (2 * HALF_WIDTH)
      column = np.clip((x + HALF_WIDTH) * scale, 0, last)
      row = np.clip((y + HALF_WIDTH) * scale, 0, last)
      c0 = np.minimum(column.astype(np.intp), last - 1)
      r0 = np.minimum(row.astype(np.intp), last - 1)
      tc, tr = column - c0, row - r0
      flat = self._heights.reshape(-1)
      corner = r0 * self._points + c0
      h00, h01 = flat[corner], flat[corner + 1]
      h10, h11 = flat[corner + self._points], flat[corner + self._points + 1]
      # MuJoCo's two triangles per cell, split along the diagonal from (r, c) to (r+1, c+1).
      data = np.where(tc >= tr, h00 + tc * (h01 - h00) + tr * (h11 - h01),
                      h00 + tr * (h10 - h00) + tc * (h11 - h10))
      height = self._low + self.terrain.roughness * data
      outside = (np.abs(x) > HALF_WIDTH) | (np.abs(y) > HALF_WIDTH)
      if outside.any():
        height = np.where(outside, self._low, height)
    else:
      height = np.zeros(x.shape)
    top = 2 * BOX_HALF_SIZE[2]
    for (cx, cy), yaw in zip(self.box_centres.tolist(), self.box_yaws.tolist()):
      cos, sin = math.cos(yaw), math.sin(yaw)
      dx, dy = x - cx, y - cy
      inside = ((np.abs(dx * cos + dy * sin) <= BOX_HALF_SIZE[0]) &
                (np.abs(dy * cos - dx * sin) <= BOX_HALF_SIZE[1]))
      height = np.where(inside, np.maximum(height, top), height)
    return height

  def scan(self, position, orientation):
    """The height scan: the torso's height above the ground at SCAN_POINTS x SCAN_POINTS points
    of its yaw frame (row i: SCAN_OFFSETS[i] m ahead; column j: SCAN_OFFSETS[j] m to the left),
    flattened [..., 49].

    Args:
      position: [..., 3] the torso's world position.
      orientation: [..., 9] its rotation matrix (torso to world), flattened row-major.
    """
    position, orientation = np.asarray(position), np.asarray(orientation)
    hx, hy = orientation[..., 0:1], orientation[..., 3:4]  # The torso's x-axis in the plane.
    norm = np.hypot(hx, hy)
    upright = norm > 1e-9  # Pointing straight up or down, the heading is +x.
    hx = np.where(upright, hx / np.where(upright, norm, 1.0), 1.0)
    hy = np.where(upright, hy / np.where(upright, norm, 1.0), 0.0)
    ahead, left = _SCAN_GRID
    x = position[..., 0:1] + ahead * hx - left * hy
    y = position[..., 1:2] + ahead * hy + left * hx
    return position[..., 2:3] - self.height(np.stack([x, y], -1))


# The scan's points in the yaw frame, [49] each: metres ahead, and to the left.
_SCAN_GRID = tuple(grid.ravel() for grid in np.meshgrid(SCAN_OFFSETS, SCAN_OFFSETS,
                                                        indexing='ij'))


def _upload_heightfield(physics, field):
  """Sends the new heights to the physics' rendering context, where it has made one."""
  contexts = getattr(physics, '_contexts', None)  # Not `physics.contexts`: that makes one.
  if contexts:
    with contexts.gl.make_current() as ctx:
      import mujoco  # pylint: disable=g-import-not-at-top
      ctx.call(mujoco.mjr_uploadHField, physics.model.ptr, contexts.mujoco.ptr, field)
