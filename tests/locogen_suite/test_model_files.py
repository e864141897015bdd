"""locogen_suite/models/, the shipped MJCF files: one definition of the robot, models that load by
path, and a suite model that is the one the tasks had before the robot got a file of its own.

tests/data/locogen_ant_before_issue_10.xml is xml/locogen_ant.xml as it was, when it was the
only definition of the model; tests/data/reference_rollouts.npz holds rollouts of every task
recorded with it (and with the closure-based tolerances of that time), on last week's MuJoCo.
tests/data/reference_observations.npz holds the observations of the same replays, recorded at
commit 22afafe with MuJoCo 4.1.0, dm_control 1.0.53 and numpy 2.4.6. Both are compared within a
tolerance, since they come from other installs. If xml/locogen_ant.xml is out of date, rewrite it
from ant.xml and locogen_arena.xml with:

  python -c "from locogen_suite import locogen_ant as a; open('xml/locogen_ant.xml', 'wb').write(a.get_model_and_assets()[0])"

After an intended change of an observation, record them again (and say why in the commit) with:

  python -c "from tests.locogen_suite import test_model_files as t; t.record_observations()"

A task added since gets its rollout and observations recorded once, beside the others (the terrain
tasks' were recorded at issue 34 with MuJoCo 4.2.0, dm_control 1.0.53 and numpy 2.4.6):

  python -c "from tests.locogen_suite import test_model_files as t; t.record_rollouts(['goto_rough'])"
"""

import collections
import json
import pathlib

from dm_control import mjcf
from dm_control.suite import common
from lxml import etree
import mujoco
import numpy as np
import pytest

import locogen_suite
from locogen_suite import locogen_ant
from tests import helpers
from tests import test_packaging as packaging

_DATA = pathlib.Path(helpers.REPO) / 'tests' / 'data'
_BEFORE = _DATA / 'locogen_ant_before_issue_10.xml'
_OBSERVATIONS = _DATA / 'reference_observations.npz'
_XML = pathlib.Path(helpers.REPO) / 'xml'
_MODELS = ('ant', 'locogen_ant', 'locogen_arena')
# What the suite's Physics and tasks read by name.
_NAMED = {'body': ['torso', 'goal'], 'sensor': ['torso_velocimeter', 'torso_gyro'],
          'joint': ['root'], 'camera': ['tracking', 'overhead', 'top']}


def _model_before(goal=True):
  xml_string = _BEFORE.read_bytes()
  if not goal:  # As the walk tasks' models were made.
    root = etree.XML(xml_string)
    body = root.find('.//body[@name="goal"]')
    body.getparent().remove(body)
    xml_string = etree.tostring(root)
  return mujoco.MjModel.from_xml_string(xml_string, common.ASSETS)


def _model_now(goal=True):
  return mujoco.MjModel.from_xml_string(*locogen_ant.get_model_and_assets(goal=goal))


def _names(model, kind):
  obj = getattr(mujoco.mjtObj, f'mjOBJ_{kind.upper()}')
  count = {'body': model.nbody, 'joint': model.njnt, 'geom': model.ngeom, 'site': model.nsite,
           'camera': model.ncam, 'light': model.nlight, 'actuator': model.nu,
           'sensor': model.nsensor, 'material': model.nmat, 'texture': model.ntex}[kind]
  return [mujoco.mj_id2name(model, obj, i) for i in range(count)]


def _numeric_fields(model):
  """Every array and number of an MjModel, by name (sizes, options and all element arrays)."""
  fields = {}
  for name in dir(model):
    if name.startswith('_'):
      continue
    value = getattr(model, name)
    if isinstance(value, np.ndarray) or isinstance(value, (int, float)):
      fields[name] = value
  for name in dir(model.opt):
    if not name.startswith('_') and isinstance(getattr(model.opt, name), (int, float, np.ndarray)):
      fields[f'opt.{name}'] = getattr(model.opt, name)
  return fields


@pytest.mark.parametrize('name', _MODELS)
def test_every_shipped_model_loads_by_path(name):
  path = locogen_suite.model_path(name)
  assert pathlib.Path(path).is_file()
  model = mujoco.MjModel.from_xml_path(path)
  root = mjcf.from_path(path)
  physics = mjcf.Physics.from_mjcf_model(root)
  assert physics.model.nq == model.nq and physics.model.nbody == model.nbody


def test_model_names_are_the_xml_files():
  assert locogen_suite.model_names() == sorted(path.stem for path in _XML.glob('*.xml'))
  assert set(_MODELS) <= set(locogen_suite.model_names())


@pytest.mark.parametrize('name', ['cheetah', 'common/materials', '../setup', ''])
def test_model_path_rejects_other_names(name):
  with pytest.raises(ValueError, match='valid models'):
    locogen_suite.model_path(name)


def test_shipped_locogen_ant_is_the_assembled_model():
  # Byte for byte: the file is get_model_and_assets() written out (see the docstring to rewrite it).
  shipped = pathlib.Path(locogen_suite.model_path('locogen_ant')).read_bytes()
  assert shipped == locogen_ant.get_model_and_assets()[0]
  by_path = mujoco.MjModel.from_xml_path(locogen_suite.model_path('locogen_ant'))
  for field, value in _numeric_fields(_model_now()).items():
    np.testing.assert_array_equal(_numeric_fields(by_path)[field], value, err_msg=field)


def test_robot_file_holds_the_robot_only():
  root = etree.parse(locogen_suite.model_path('ant')).getroot()
  assert not root.findall('.//freejoint') and not root.findall('.//joint[@type="free"]')
  assert not root.findall('.//light')
  assert not root.findall('.//geom[@type="plane"]')
  assert not root.findall('.//body[@mocap="true"]')
  assert root.find('.//body[@name="goal"]') is None
  model = mujoco.MjModel.from_xml_path(locogen_suite.model_path('ant'))
  assert (model.nq, model.nv, model.nu, model.nsensor) == (8, 8, 8, 2)
  # Unprefixed names, as the suite's Physics reads them.
  assert _names(model, 'body')[1] == 'torso'
  assert _names(model, 'sensor') == ['torso_velocimeter', 'torso_gyro']


def test_robot_is_defined_once():
  # The robot's elements exist in ant.xml only; the arena has none of them.
  arena = etree.parse(locogen_suite.model_path('locogen_arena')).getroot()
  assert not arena.findall('.//joint') and not arena.findall('.//actuator/*')
  assert not arena.findall('.//sensor/*') and not arena.findall('.//default')
  assert arena.find('.//body[@name="torso"]') is None


@pytest.mark.parametrize('goal', [True, False])
def test_assembled_model_is_the_model_from_before(goal):
  before, now = _model_before(goal), _model_now(goal)
  for kind in ('body', 'joint', 'geom', 'site', 'camera', 'light', 'actuator', 'sensor',
               'material', 'texture'):
    assert _names(now, kind) == _names(before, kind), kind
  fields_before, fields_now = _numeric_fields(before), _numeric_fields(now)
  assert fields_now.keys() == fields_before.keys()
  for field, value in fields_before.items():
    np.testing.assert_array_equal(fields_now[field], value, err_msg=field)


def test_physics_reads_the_same_names():
  physics = locogen_ant.Physics.from_xml_string(*locogen_ant.get_model_and_assets(goal=True))
  for kind, names in _NAMED.items():
    for name in names:
      assert physics.model.name2id(name, kind) >= 0, (kind, name)
  assert (physics.model.nq, physics.model.nv, physics.model.nu) == (15, 14, 8)


@pytest.mark.parametrize('goal', [True, False])
def test_assembled_model_steps_as_the_model_from_before(goal):
  # The same random controls from the same random states: bit for bit the same states.
  models = _model_before(goal), _model_now(goal)
  datas = [mujoco.MjData(model) for model in models]
  rng = np.random.RandomState(0)
  for episode in range(3):
    qpos = models[0].qpos0.copy()
    qpos[2] = 0.75
    qpos[3:7] = rng.randn(4)
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    qpos[7:] = rng.uniform(*models[0].jnt_range[1:].T)
    qvel = rng.randn(models[0].nv)
    for model, data in zip(models, datas):
      mujoco.mj_resetData(model, data)
      data.qpos[:], data.qvel[:] = qpos, qvel
    for _ in range(300):
      ctrl = rng.uniform(-1, 1, models[0].nu)
      for model, data in zip(models, datas):
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
      for attribute in ('qpos', 'qvel', 'qacc', 'sensordata', 'xpos', 'xmat'):
        np.testing.assert_array_equal(getattr(datas[1], attribute), getattr(datas[0], attribute),
                                      err_msg=f'{attribute} in episode {episode}')


# The reference rollouts were recorded on another install (last week's MuJoCo). A release of MuJoCo
# or numpy may honestly round differently in the last place, so they are compared within a
# tolerance: relative 1e-6, plus 1e-8 absolute for values near zero. Re-synchronised every 10
# steps (see _replay), MuJoCo 4.1.0's replays use at most 5e-6 of that tolerance (relative
# differences up to 5e-12), while a change of 1e-4 in the gear, a reward or an observation
# exceeds it 98-fold or more (test_the_replay_fails_on_a_change_of_model_reward_or_observation).
_RTOL, _ATOL = 1e-6, 1e-8
_RESYNC = 10  # Steps between the recorded states, each the start of the next segment.
_RECORDED_TASKS = ('walk', 'walk_pos_x', 'walk_neg_x', 'walk_pos_y', 'walk_neg_y', 'goto',
                   'walk_rough', 'goto_rough', 'goto_obstacles')
_RECORDED_STEPS = 150


def _recorded_tasks(reference):
  """The tasks with rollouts in `reference`: a task added since has none, and is not replayed."""
  return sorted({key[:-len('_rewards')] for key in reference.files if key.endswith('_rewards')})


def _replay(task_name, steps, states, change=None):
  """Steps `task_name` as its reference rollout was recorded: task seed 3, action seed 5.

  Contacts make a free rollout chaotic: a difference in the last place grows about 10-fold every
  10 steps (MuJoCo 4.1.0 against the recording: from 1e-13 to 1e-4 relative within 100 steps). So
  each segment of _RESYNC steps starts from the recorded state at its start (unless an episode
  ended there, and the next one starts from its seed), and every difference is that of at most
  _RESYNC steps.

  Args:
    task_name: A locogen_ant task.
    steps: Control steps to take (episodes that end start again).
    states: The recorded [qpos, qvel, sensordata] of every _RESYNC-th step; None: a free run
      (what `record_rollouts` records).
    change: Optional `change(env)`, called once the environment is loaded (a check's injected
      change of model, reward or observation).

  Returns:
    The rewards of every step, and the states and observations of every _RESYNC-th step.
  """
  env = locogen_suite.load('locogen_ant', task_name, task_kwargs={'random': 3})
  if change is not None:
    change(env)
  physics, rng = env.physics, np.random.RandomState(5)
  nq, nv = physics.model.nq, physics.model.nv
  env.reset()
  rewards, replayed, observations = [], [], collections.defaultdict(list)
  for step in range(steps):
    time_step = env.step(rng.uniform(-1, 1, 8))
    rewards.append(np.nan if time_step.reward is None else time_step.reward)
    recorded = step % _RESYNC == _RESYNC - 1
    if recorded:
      data = physics.data
      replayed.append(np.concatenate([data.qpos, data.qvel, data.sensordata]))
      for key, value in time_step.observation.items():
        observations[key].append(np.array(value, np.float64).ravel())
    if time_step.last():
      env.reset()
    elif recorded and states is not None:
      state = states[step // _RESYNC]
      physics.data.qpos[:], physics.data.qvel[:] = state[:nq], state[nq:nq + nv]
      physics.forward()
  return (np.array(rewards), np.array(replayed),
          {key: np.array(values) for key, values in observations.items()})


def _assert_replays(task_name, reference, recorded_observations, change=None):
  """AssertionError unless `task_name` replays its reference rollout, to _RTOL and _ATOL."""
  expected_rewards = reference[f'{task_name}_rewards']
  expected_states = reference[f'{task_name}_states']
  rewards, states, observations = _replay(task_name, len(expected_rewards), expected_states,
                                          change)
  # States first: a change of model shows there, one of reward only in the rewards.
  np.testing.assert_allclose(states, expected_states, rtol=_RTOL, atol=_ATOL,
                             err_msg=f'{task_name} states')
  np.testing.assert_allclose(rewards, expected_rewards, rtol=_RTOL, atol=_ATOL,
                             err_msg=f'{task_name} rewards')
  prefix = f'{task_name}/'
  for key in sorted(recorded_observations.files):
    if key.startswith(prefix):
      name = key[len(prefix):]
      assert name in observations, f'{task_name} has no observation {name!r}'
      np.testing.assert_allclose(observations[name], recorded_observations[key], rtol=_RTOL,
                                 atol=_ATOL, err_msg=f'{task_name} observation {name}')


def record_observations(path=_OBSERVATIONS):
  """Records the observations of every replayed task to `path` (see the module docstring)."""
  from agents.utils import files  # pylint: disable=g-import-not-at-top
  reference = np.load(_DATA / 'reference_rollouts.npz')
  arrays = {}
  for task_name in _recorded_tasks(reference):
    states = reference[f'{task_name}_states']
    _, _, observations = _replay(task_name, len(reference[f'{task_name}_rewards']), states)
    arrays.update({f'{task_name}/{key}': value for key, value in observations.items()})
  with files.atomic_path(str(path)) as temporary:
    np.savez(temporary, **arrays)


def record_rollouts(task_names, rollouts=_DATA / 'reference_rollouts.npz',
                    observations=_OBSERVATIONS):
  """Records the rollouts and observations of tasks that have none yet (see the module
  docstring), beside the recorded ones, which are kept as they are."""
  from agents.utils import files  # pylint: disable=g-import-not-at-top
  reference, recorded = dict(np.load(rollouts)), dict(np.load(observations))
  for task_name in task_names:
    if f'{task_name}_rewards' in reference:
      raise ValueError(f'{task_name} is recorded already; its recording stays as it is.')
    rewards, states, seen = _replay(task_name, _RECORDED_STEPS, None)  # A free run.
    reference[f'{task_name}_rewards'] = np.array(rewards)
    reference[f'{task_name}_states'] = states
    recorded.update({f'{task_name}/{key}': value for key, value in seen.items()})
  for path, arrays in ((rollouts, reference), (observations, recorded)):
    with files.atomic_path(str(path)) as temporary:
      np.savez(temporary, **arrays)


def test_every_task_replays_the_rollouts_recorded_before():
  # Rewards and states of every recorded task, as recorded with the old model file (and the old
  # tolerances) before issue 10, and their observations as recorded since; to _RTOL and _ATOL.
  reference = np.load(_DATA / 'reference_rollouts.npz')
  recorded_observations = np.load(_OBSERVATIONS)
  tasks = _recorded_tasks(reference)
  assert set(_RECORDED_TASKS) <= set(tasks), tasks
  assert {key.split('/')[0] for key in recorded_observations.files} == set(tasks)
  for task_name in tasks:
    _assert_replays(task_name, reference, recorded_observations)


def _scale_reward(env):
  get_reward = env.task.get_reward
  env.task.get_reward = lambda physics: get_reward(physics) * (1 + 1e-4)


def _scale_gear(env):
  env.physics.model.actuator_gear[:, 0] *= 1 + 1e-4  # 150 -> 150.015.


def _scale_observation(env):
  get_observation = env.task.get_observation

  def changed(physics):
    observation = get_observation(physics)
    observation['torso_velocity'] = observation['torso_velocity'] * (1 + 1e-4)
    return observation
  env.task.get_observation = changed


@pytest.mark.parametrize('task_name', ['walk_pos_x', 'goto'])
@pytest.mark.parametrize('change, fails', [
    (_scale_reward, 'rewards'), (_scale_gear, 'states'),
    (_scale_observation, 'observation torso_velocity')])
def test_the_replay_fails_on_a_change_of_model_reward_or_observation(task_name, change, fails):
  # The tolerance takes a new release's rounding, not a real change: 1e-4 of one quantity fails.
  reference = np.load(_DATA / 'reference_rollouts.npz')
  recorded_observations = np.load(_OBSERVATIONS)
  with pytest.raises(AssertionError, match=f'{task_name} {fails}'):
    _assert_replays(task_name, reference, recorded_observations, change)


def test_shipped_assets_are_dm_controls():
  # The models render as they did with dm_control.suite.common's assets.
  shipped = locogen_ant.model_assets()
  assert shipped.keys() == common.ASSETS.keys()
  parser = etree.XMLParser(remove_comments=True, remove_blank_text=True)
  for name, content in common.ASSETS.items():
    assert (etree.tostring(etree.XML(shipped[name], parser)) ==
            etree.tostring(etree.XML(content, parser))), name


# Built and installed as tests/test_packaging.py does it, with its fixtures: a wheel from a copy of
# the working tree, installed into a fresh venv, run from outside the repository.
source_tree = packaging.source_tree
distributions = packaging.distributions

_INSTALLED_CHECK = r'''
import json
from dm_control import composer, mjcf
from dm_control.locomotion.arenas import floors
from dm_control.locomotion.tasks import go_to_target
import mujoco
import numpy as np
import locogen_suite
from locogen_suite import walkers

paths = {}
for name in locogen_suite.model_names():
  paths[name] = locogen_suite.model_path(name)
  mujoco.MjModel.from_xml_path(paths[name])
  mjcf.Physics.from_mjcf_model(mjcf.from_path(paths[name]))
env = composer.Environment(go_to_target.GoToTarget(walker=walkers.Ant(), arena=floors.Floor()))
env.reset()
env.step(np.zeros(8))
print(json.dumps(paths))
'''


@pytest.mark.slow
def test_installed_wheel_loads_every_model_by_path(distributions, tmp_path):
  # pylint: disable=protected-access,redefined-outer-name
  python, purelib = packaging._fresh_venv(tmp_path / 'venv')
  env = packaging._clean_environment()
  packaging._run([python, '-m', 'pip', 'install', '--no-deps', '--no-index',
                  '--no-build-isolation', '--ignore-installed', '--no-compile',
                  '--no-warn-script-location', distributions['wheel']], env=env)
  elsewhere = tmp_path / 'elsewhere'
  elsewhere.mkdir()
  output = packaging._run([python, '-c', _INSTALLED_CHECK], cwd=elsewhere, env=env)
  paths = json.loads(output.splitlines()[-1])
  assert set(_MODELS) <= set(paths)
  for path in paths.values():
    assert pathlib.Path(path).resolve().is_relative_to(purelib.resolve()), path
  assert (pathlib.Path(paths['ant']).parent / 'common' / 'materials.xml').is_file()
  license_files = list(purelib.glob('locogen-*.dist-info/licenses/LICENSE'))
  assert license_files and 'Apache License' in license_files[0].read_text()
