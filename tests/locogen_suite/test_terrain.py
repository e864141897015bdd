"""locogen_suite/terrain.py and the terrain tasks: rough ground and boxes drawn per episode, the
ground's height where MuJoCo finds it, the height scan, and the flat tasks left as they were."""

import math

import mujoco
import numpy as np
import pytest

import locogen_suite
from locogen_suite import locogen_ant
from locogen_suite import terrain


def _load(task, **kwargs):
  return locogen_suite.load('locogen_ant', task, task_kwargs=dict(kwargs, random=kwargs.pop(
      'random', 0)))


def _ray_height(physics, xy):
  """The highest static surface under `xy`, by MuJoCo's own ray cast (the Ant's bodies and the
  goal marker left out: only geoms of the world body count)."""
  geom = np.zeros(1, np.int32)
  model, data = physics.model.ptr, physics.data.ptr
  start = np.array([xy[0], xy[1], 5.0])
  while True:
    distance = mujoco.mj_ray(model, data, start, np.array([0.0, 0.0, -1.0]), None, 1, -1, geom)
    assert distance >= 0, xy
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom[0])
    if model.geom_bodyid[geom[0]] == 0 and name != 'goal':
      return start[2] - distance
    start = start - np.array([0.0, 0.0, distance + 1e-6])  # Past the Ant or the marker.


@pytest.mark.parametrize('kwargs, message', [
    (dict(roughness=-0.1), 'roughness'), (dict(roughness=2.0), 'roughness'),
    (dict(roughness=float('nan')), 'roughness'), (dict(roughness='rough'), 'roughness'),
    (dict(roughness=True), 'roughness'), (dict(obstacles=-1), 'obstacles'),
    (dict(obstacles=1.5), 'obstacles'), (dict(obstacles=9), 'obstacles'),
    (dict(height_scan='yes'), 'height_scan')])
def test_bad_terrain_arguments_raise_naming_them(kwargs, message):
  with pytest.raises(ValueError, match=message):
    terrain.Terrain(**kwargs)
  with pytest.raises(ValueError, match=message):
    _load('goto', **kwargs)


def test_obstacles_need_a_goal():
  with pytest.raises(TypeError):
    _load('walk', obstacles=2)  # The walk tasks take no boxes: there is no goal to block.


def test_the_flat_tasks_build_the_model_they_always_had():
  env = _load('goto')
  assert env.task.terrain == terrain.FLAT and env.task.ground is None
  env.reset()
  assert env.task.ground is None  # Nothing drawn, so every seed's episodes stay as they were.
  flat = env.physics.model
  rough = _load('goto_rough').physics.model
  assert flat.nhfield == 0 and rough.nhfield == 1
  assert flat.ngeom + 1 == rough.ngeom
  assert _load('goto_obstacles').physics.model.ngeom == flat.ngeom + 3


def test_rough_ground_is_drawn_per_episode_from_the_task_seed():
  env = _load('goto_rough', roughness=0.4, random=7)
  heights = []
  for _ in range(2):
    env.reset()
    heights.append(env.task.ground.height(np.stack(np.meshgrid(
        np.linspace(-10, 10, 41), np.linspace(-10, 10, 41)), -1)))
  assert not np.allclose(heights[0], heights[1])  # A new ground every episode.
  again = _load('goto_rough', roughness=0.4, random=7)
  again.reset()
  first = again.task.ground.height(np.stack(np.meshgrid(
      np.linspace(-10, 10, 41), np.linspace(-10, 10, 41)), -1))
  np.testing.assert_array_equal(first, heights[0])  # The same seed, the same ground.
  for h in heights:
    assert -0.2 - 1e-12 <= h.min() and h.max() <= 0.2 + 1e-12  # Within +-roughness/2.
    assert np.ptp(h) > 0.2  # And it uses most of that range.


def test_the_start_is_flat_and_the_ant_starts_clear_of_the_ground():
  env = _load('goto_rough', roughness=1.0)
  for _ in range(3):
    env.reset()
    angles = np.linspace(-np.pi, np.pi, 24)
    ring = np.stack([np.cos(angles), np.sin(angles)], -1)
    # Flat within 1 m: every sample there, and so every point whose cell's corners are there.
    np.testing.assert_array_equal(env.task.ground.height(0.8 * ring), 0.0)
    assert env.task.ground.height(3.0 * ring).std() > 0.05
    assert env.physics.data.ncon == 0  # Every start pose is clear of the ground, as on flat.


@pytest.mark.parametrize('task, kwargs', [('goto_rough', {}), ('goto_rough', {'roughness': 1.0}),
                                          ('walk_rough', {}), ('goto_obstacles', {})])
def test_the_height_is_where_mujoco_finds_the_ground(task, kwargs):
  env = _load(task, **kwargs)
  env.reset()
  rng = np.random.default_rng(0)
  points = rng.uniform(-9, 9, (400, 2))
  if task == 'goto_obstacles':  # Most points on or near a box: edges, corners, tops.
    centres = env.task.ground.box_centres
    points = np.concatenate([points, np.repeat(centres, 150, 0) +
                             rng.uniform(-0.8, 0.8, (150 * len(centres), 2))])
  expected = np.array([_ray_height(env.physics, xy) for xy in points])
  actual = env.task.ground.height(points)
  np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-7)  # Float32 heights.
  np.testing.assert_array_equal(env.task.ground.height(points.reshape(10, -1, 2)),
                                actual.reshape(10, -1))


def test_beyond_the_heightfield_the_plane_lies_at_its_lowest_level():
  env = _load('goto_rough', roughness=0.4)
  env.reset()
  for xy in ((20.0, 0.0), (0.0, -30.0), (17.0, 17.0)):
    assert _ray_height(env.physics, xy) == pytest.approx(-0.2, abs=1e-9)
    assert env.task.ground.height(np.array(xy)) == pytest.approx(-0.2, abs=1e-9)


def _segment_distance(point, start, end):
  line = end - start
  t = np.clip(np.dot(point - start, line) / np.dot(line, line), 0, 1)
  return np.linalg.norm(point - (start + t * line))


def test_boxes_block_the_straight_line_and_leave_the_goal_reachable():
  env = _load('goto_obstacles', random=3)
  reach = math.hypot(*terrain.BOX_HALF_SIZE[:2])
  for _ in range(40):
    env.reset()
    ground, goal = env.task.ground, env.physics.goal_position()
    centres = ground.box_centres
    assert 4 <= np.linalg.norm(goal) <= 8
    # The first box stands across the line: within 0.3 m of it, less than its half-width.
    assert _segment_distance(centres[0], np.zeros(2), goal) <= 0.3
    line = np.linspace(0, 1, 200)[:, None] * goal
    assert ground.height(line).max() == pytest.approx(0.8)
    for i, centre in enumerate(centres):
      assert np.linalg.norm(centre) >= 1.2 + reach  # Clear of the start ...
      assert np.linalg.norm(centre - goal) >= 0.5 + 0.8 + reach  # ... and of the goal disc.
      for other in centres[i + 1:]:
        assert np.linalg.norm(centre - other) >= 2 * reach + 2.0  # A gap wider than the Ant.


def test_the_ant_collides_with_a_box():
  env = _load('goto_obstacles')
  env.reset()
  physics = env.physics
  box = physics.model.name2id('obstacle_0', 'geom')
  physics.data.qpos[:2] = env.task.ground.box_centres[0]  # The torso inside the box.
  physics.data.qpos[2] = 0.5
  physics.forward()
  assert any(box in (c.geom1, c.geom2) for c in physics.data.contact[:physics.data.ncon])


def test_boxes_and_the_ground_stay_put_while_the_goal_is_dragged():
  env = _load('goto_obstacles', roughness=0.2)
  env.reset()
  centres, hfield = env.task.ground.box_centres.copy(), env.physics.model.hfield_data.copy()
  env.physics.set_goal_position((-3.0, 2.0))
  time_step = env.step(np.zeros(8))
  np.testing.assert_allclose(env.physics.goal_vector(), np.array([-3.0, 2.0]) -
                             env.physics.torso_position()[:2])
  assert time_step.observation['command'] is not None
  np.testing.assert_array_equal(env.task.ground.box_centres, centres)
  np.testing.assert_array_equal(env.physics.model.hfield_data, hfield)


@pytest.mark.parametrize('task', ['goto', 'goto_rough', 'walk_rough', 'goto_obstacles',
                                  'joystick'])
def test_the_height_scan_is_off_by_default_and_a_task_argument_turns_it_on(task):
  off = _load(task).reset().observation
  assert 'height_scan' not in off
  env = _load(task, height_scan=True)
  observation = env.reset().observation
  assert list(observation)[:-1] == list(off)
  assert observation['height_scan'].shape == (terrain.SCAN_POINTS ** 2,)
  assert env.observation_spec()['height_scan'].shape == (terrain.SCAN_POINTS ** 2,)


def test_the_height_scan_reads_the_ground_in_the_torso_yaw_frame():
  env = _load('goto_obstacles', height_scan=True)
  env.reset()
  physics = env.physics
  yaw = 0.7
  physics.data.qpos[:3] = 0.5, -0.4, 0.9
  physics.data.qpos[3:7] = math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)
  physics.forward()
  scan = env.task.get_observation(physics)['height_scan'].reshape(terrain.SCAN_POINTS,
                                                                   terrain.SCAN_POINTS)
  offsets = terrain.SCAN_OFFSETS
  for i in (0, 2, 6):
    for j in (1, 3, 5):
      x = 0.5 + offsets[i] * math.cos(yaw) - offsets[j] * math.sin(yaw)
      y = -0.4 + offsets[i] * math.sin(yaw) + offsets[j] * math.cos(yaw)
      assert scan[i, j] == pytest.approx(0.9 - env.task.ground.height(np.array([x, y])))
  # On the flat start, the scan is the torso's height everywhere.
  np.testing.assert_allclose(scan[2:5, 2:5], 0.9)


@pytest.mark.parametrize('task', ['goto_rough', 'goto_obstacles'])
def test_the_batched_observation_scans_each_state(task):
  env = _load(task, height_scan=True)
  env.reset()
  physics, rng = env.physics, np.random.default_rng(4)
  qpos, qvel, goals, expected = [], [], [], []
  for _ in range(12):
    physics.data.qpos[:3] = rng.uniform(-5, 5, 2).tolist() + [rng.uniform(0.3, 1.0)]
    physics.data.qpos[3:7] = rng.normal(size=4)
    physics.data.qpos[3:7] /= np.linalg.norm(physics.data.qpos[3:7])
    physics.forward()
    qpos.append(physics.data.qpos.copy())
    qvel.append(physics.data.qvel.copy())
    goals.append(physics.goal_position())
    expected.append(env.task.get_observation(physics)['height_scan'])
  actual = env.task.rollout_observation(np.reshape(qpos, (3, 4, -1)), np.reshape(qvel, (3, 4, -1)),
                                        np.reshape(goals, (3, 4, 2)))['height_scan']
  np.testing.assert_allclose(actual.reshape(12, -1), expected, rtol=0, atol=1e-12)


def test_the_named_levels_are_the_rough_tasks_defaults():
  assert 0 < locogen_ant.ROUGHNESS['gentle'] < locogen_ant.ROUGHNESS['hard']
  assert _load('goto_rough').task.terrain.roughness == locogen_ant.ROUGHNESS['hard']
  assert _load('walk_rough').task.terrain.roughness == locogen_ant.ROUGHNESS['hard']
  assert _load('walk_rough').task.fixed_heading is None


def test_start_states_on_rough_ground_draw_the_ground_too():
  states = {'qpos': np.tile(np.r_[0, 0, 0.75, 1, 0, 0, 0, np.zeros(8)], (3, 1)),
            'qvel': np.zeros((3, 14))}
  env = _load('walk_rough', start_states=states, start_probability=1.0)
  env.reset()
  assert env.task.start_index is not None
  assert np.ptp(env.physics.model.hfield_data) > 0.5


def test_a_roughness_range_draws_each_episode_at_its_own_level():
  env = _load('goto_rough', roughness=0.5, min_roughness=0.1, random=2)
  spans = []
  for _ in range(12):
    env.reset()
    data = env.physics.model.hfield_data
    spans.append(0.5 * np.ptp(data))  # Metres: the model is built for 0.5 m.
  assert 0.1 * 0.8 <= min(spans) and max(spans) <= 0.5
  assert np.ptp(spans) > 0.1  # The levels differ from episode to episode.
  with pytest.raises(ValueError, match='min_roughness must be at most'):
    terrain.Terrain(roughness=0.2, min_roughness=0.3)
  # A fixed roughness draws nothing more: its episodes are those of the task without a range.
  fixed = [_load('goto_rough', roughness=0.3, random=1, **extra) for extra in ({},
                                                                             {'min_roughness': 0.3})]
  for env in fixed:
    env.reset()
  np.testing.assert_array_equal(fixed[0].physics.model.hfield_data,
                                fixed[1].physics.model.hfield_data)


@pytest.mark.parametrize('task', ['goto_rough', 'goto_obstacles'])
def test_a_pickled_task_draws_into_its_own_model(task):
  import pickle  # pylint: disable=g-import-not-at-top
  env = _load(task, random=5)
  env.reset()
  copy = pickle.loads(pickle.dumps(env))
  for environment in (env, copy):
    environment.reset()
  np.testing.assert_array_equal(copy.physics.model.hfield_data, env.physics.model.hfield_data)
  np.testing.assert_array_equal(copy.physics.model.geom_pos, env.physics.model.geom_pos)
  points = np.random.default_rng(0).uniform(-8, 8, (50, 2))
  np.testing.assert_array_equal(copy.task.ground.height(points), env.task.ground.height(points))
  assert [_ray_height(copy.physics, xy) for xy in points[:10]] == pytest.approx(
      list(copy.task.ground.height(points[:10])), abs=1e-7)
