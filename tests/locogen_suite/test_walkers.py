"""locogen_suite/walkers.py: the Ant walker in dm_control's own locomotion arenas and tasks."""

import os
import warnings

from dm_control import composer
from dm_control import mjcf
from dm_control.locomotion.arenas import corridors as corridor_arenas
from dm_control.locomotion.arenas import floors
from dm_control.locomotion.tasks import corridors
from dm_control.locomotion.tasks import go_to_target
import numpy as np
import pytest

import locogen_suite
from locogen_suite import walkers

_RENDERING = os.environ.get('MUJOCO_GL') != 'disable'
# The suite's rates, which its policies were trained at.
_SUITE_RATES = {'physics_timestep': 0.01, 'control_timestep': 0.05}


def _go_to_target(**kwargs):
  return go_to_target.GoToTarget(walker=walkers.Ant(), arena=floors.Floor(), **kwargs)


def _run_through_corridor(**kwargs):
  task = corridors.RunThroughCorridor(walker=walkers.Ant(), arena=corridor_arenas.EmptyCorridor(),
                                      **kwargs)
  if not _RENDERING:  # The task observes the egocentric camera.
    task._walker.observables.egocentric_camera.enabled = False  # pylint: disable=protected-access
  return task


def _assert_finite(time_step):
  for key, value in time_step.observation.items():
    assert np.all(np.isfinite(value)), key
  if time_step.reward is not None:
    assert np.isfinite(time_step.reward)


@pytest.mark.parametrize('make_task', [_go_to_target, _run_through_corridor])
def test_builds_resets_and_steps_in_dm_controls_tasks(make_task):
  env = composer.Environment(make_task(), random_state=0)
  rng = np.random.RandomState(0)
  spec = env.action_spec()
  assert spec.shape == (8,)
  resets = 0
  time_step = env.reset()
  _assert_finite(time_step)
  for _ in range(60):
    time_step = env.step(rng.uniform(spec.minimum, spec.maximum))
    _assert_finite(time_step)
    if time_step.last():
      resets += 1
      time_step = env.reset()
  # Random actions tip the ant over now and then; each time the task resets it.
  assert resets < 60


@pytest.mark.skipif(not _RENDERING, reason='Rendering is switched off.')
def test_egocentric_camera_renders():
  env = composer.Environment(_run_through_corridor(), random_state=0)
  image = env.reset().observation['walker/egocentric_camera']
  assert image.shape[-1] == 3 and image.std() > 0


def test_walker_parts():
  walker = walkers.Ant()
  assert walker.root_body.name == 'torso'
  assert [actuator.name for actuator in walker.actuators] == [
      f'{leg}_{part}' for leg in ('front_left', 'front_right', 'back_left', 'back_right')
      for part in ('hip', 'ankle')]
  assert [joint.name for joint in walker.observable_joints] == [a.name for a in walker.actuators]
  assert walker.egocentric_camera.name == 'egocentric'
  assert len(walker.end_effectors) == len(walker.ground_contact_geoms) == 4
  # Like dm_control's walkers: no free joint of its own, the arena gives it one.
  assert [joint.tag for joint in walker.mjcf_model.find_all('joint')] == ['joint'] * 8
  arena = floors.Floor()
  walker.create_root_joints(arena.attach(walker))
  physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
  assert physics.model.nq == 15 and physics.model.nu == 8


def test_upright_pose_is_within_the_joint_ranges():
  walker = walkers.Ant()
  arena = floors.Floor()
  walker.create_root_joints(arena.attach(walker))
  physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
  walker.reinitialize_pose(physics, np.random.RandomState(0))
  joints = physics.bind(walker.observable_joints)
  assert np.all(joints.range[:, 0] < joints.qpos) and np.all(joints.qpos < joints.range[:, 1])
  assert physics.bind(walker.root_body).xpos[2] == pytest.approx(0.75)


@pytest.mark.parametrize('make_task', [_go_to_target, _run_through_corridor])
def test_tasks_enable_every_observable_the_adapter_reads(make_task):
  env = composer.Environment(make_task(), random_state=0)
  observation = env.reset().observation
  suite = walkers.suite_observation(observation)
  assert list(suite) == list(walkers.SUITE_OBSERVABLES)


def test_suite_observation_is_the_suites_observation_in_the_same_state():
  # Put the walker in a suite task's state: each adapted observable equals the suite's key.
  suite_env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 2})
  suite_env.reset()
  for _ in range(10):
    time_step = suite_env.step(np.random.RandomState(1).uniform(-1, 1, 8))
  expected = time_step.observation
  task = _go_to_target(**_SUITE_RATES)
  env = composer.Environment(task, random_state=0)
  env.reset()
  walker, physics = task._walker, env.physics  # pylint: disable=protected-access
  source = suite_env.physics.data
  with physics.reset_context():
    root = physics.bind(mjcf.get_frame_freejoint(walker.mjcf_model))
    root.qpos[:], root.qvel[:] = source.qpos[:7], source.qvel[:6]
    joints = physics.bind(walker.observable_joints)
    joints.qpos[:], joints.qvel[:] = source.qpos[7:], source.qvel[6:]
  observation = {f'walker/{name}': np.asarray(walker.observables.get_observable(name)(physics))
                 for name in walkers.SUITE_OBSERVABLES.values()}
  adapted = walkers.suite_observation(observation)
  for key, value in adapted.items():
    assert value.shape == expected[key].shape, key
    np.testing.assert_allclose(value, expected[key], rtol=0, atol=1e-9, err_msg=key)


@pytest.mark.parametrize('contacts,seconds,distance', [
    ('composer', 5, 5.0),  # dm_control's arena as it comes: elliptic cones, noslip.
    ('suite', 10, 12.0),  # The contacts it was trained with: pyramidal cones, no noslip.
])
def test_pretrained_walk_primitive_walks_forward_in_a_corridor(contacts, seconds, distance):
  pytest.importorskip('torch')
  import agents  # pylint: disable=g-import-not-at-top
  with warnings.catch_warnings():
    warnings.simplefilter('ignore')  # The shipped primitives predate content hashes.
    primitive = agents.load_policy(os.path.join(os.path.dirname(agents.__file__), 'pretrained',
                                                'walk_pos_x.pt'))
  policy = walkers.SuitePolicy(primitive)
  # dm_control's own task and arena, at the suite's rates.
  task = _run_through_corridor(**_SUITE_RATES)
  if contacts == 'suite':
    task.root_entity.mjcf_model.option.cone = 'pyramidal'
    task.root_entity.mjcf_model.option.noslip_iterations = 0
  env = composer.Environment(task, random_state=0, time_limit=seconds)
  time_step = env.reset()
  torso = env.physics.bind(task._walker.root_body)  # pylint: disable=protected-access
  start = torso.xpos.copy()
  returns = 0.0
  while not time_step.last():
    time_step = env.step(policy(time_step))
    returns += time_step.reward
  forward, sideways = (torso.xpos - start)[:2]
  # The corridor runs along +x, the primitive's heading; it walks about 1.9 m/s in the suite.
  assert forward > distance and abs(sideways) < forward / 3
  assert returns > 0
  if contacts == 'suite':
    assert time_step.discount == 1.0  # It neither fell nor touched the floor with its body.
