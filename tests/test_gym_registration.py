"""`import locogen_suite` registers the Gymnasium ids, lazily; render rate, modes and action dtype.

Each import behaviour is checked in a fresh interpreter, where nothing has been imported yet.
"""

import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip('gymnasium')
pytest.importorskip('shimmy')

# pylint: disable=g-import-not-at-top,wrong-import-position
from shimmy import dm_control_compatibility

import locogen_suite
from locogen_suite import display
from locogen_suite import gym_envs

_IMPORT_BUDGET_S = 0.05  # The ceiling on what registering the ids may add to the import.


def _python(code, env=None):
  """Runs `code` in a fresh interpreter; returns its last line of output, parsed as JSON."""
  result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, check=False, env=env)
  assert result.returncode == 0, result.stderr[-3000:]
  return json.loads(result.stdout.strip().splitlines()[-1])


def test_import_registers_the_ids_without_importing_gymnasium():
  report = _python(
      'import json, sys\n'
      'import locogen_suite\n'
      'imported = {m: m in sys.modules for m in ("gymnasium", "shimmy")}\n'
      'import gymnasium as gym\n'
      'gym.register_envs(locogen_suite)\n'
      'after = {m: m in sys.modules for m in ("shimmy",)}\n'
      'env = gym.make("locogen/AntGoto-v0", goal=(3, 0))\n'
      'obs, _ = env.reset(seed=0)\n'
      'env.step(env.action_space.sample())\n'
      'print(json.dumps({"imported": imported, "after": after, "keys": sorted(obs),\n'
      '                  "goal": env.unwrapped.physics.goal_position().tolist()}))\n')
  # Importing the package imports neither; importing gymnasium then registers without Shimmy.
  assert report['imported'] == {'gymnasium': False, 'shimmy': False}
  assert report['after'] == {'shimmy': False}
  assert 'command' in report['keys'] and report['goal'] == [3, 0]


def test_import_after_gymnasium_registers_the_ids():
  report = _python(
      'import json\n'
      'import gymnasium as gym\n'
      'import locogen_suite\n'
      'from locogen_suite import gym_envs\n'
      'print(json.dumps([id_ in gym.registry for id_ in gym_envs.ENV_IDS]))\n')
  assert report and all(report)


def test_prefixed_ids_still_work_without_importing_locogen_suite():
  report = _python(
      'import json, sys\n'
      'import gymnasium as gym\n'
      'env = gym.make("locogen_suite.gym_envs:locogen/AntWalkPosX-v0")\n'
      'env.reset(seed=0)\n'
      'print(json.dumps(env.metadata["render_fps"]))\n')
  assert report == 20


def test_import_works_where_gymnasium_is_missing():
  # sys.modules[name] = None is how Python marks a module as unavailable.
  report = _python(
      'import json, sys, warnings\n'
      'warnings.simplefilter("error")\n'
      'sys.modules["gymnasium"] = None\n'
      'import locogen_suite\n'
      'try:\n'
      '  import gymnasium\n'
      '  missing = False\n'
      'except ImportError:\n'
      '  missing = True\n'
      'print(json.dumps({"missing": missing, "gym_envs": "locogen_suite.gym_envs" in sys.modules,'
      ' "tasks": len(locogen_suite.ALL_TASKS)}))\n')
  assert report == {'missing': True, 'gym_envs': False, 'tasks': len(locogen_suite.ALL_TASKS)}


def test_registering_costs_less_than_the_budget():
  # What registering adds to `import locogen_suite` when gymnasium is already imported (where it
  # is not, the finder waits, and costs nothing): importing gym_envs and registering every id.
  # The best of five, as the machine may be busy.
  report = _python(
      'import json, sys, time\n'
      'import gymnasium as gym\n'
      'import locogen_suite\n'
      'from locogen_suite import gym_envs\n'
      'times = []\n'
      'for _ in range(5):\n'
      '  del sys.modules["locogen_suite.gym_envs"], locogen_suite.gym_envs\n'
      '  for id_ in gym_envs.ENV_IDS:\n'
      '    del gym.registry[id_]\n'
      '  start = time.perf_counter()\n'
      '  locogen_suite._register_gymnasium_ids()\n'
      '  times.append(time.perf_counter() - start)\n'
      'print(json.dumps({"seconds": min(times),\n'
      '                  "registered": all(i in gym.registry for i in gym_envs.ENV_IDS)}))\n')
  assert report['registered']
  assert report['seconds'] < _IMPORT_BUDGET_S


def test_render_modes_are_shimmys():
  assert list(gym_envs.RENDER_MODES) == dm_control_compatibility.DmControlCompatibilityV0.metadata[
      'render_modes']


@pytest.mark.parametrize('id_', gym_envs.ENV_IDS)
def test_render_fps_is_the_control_rate_and_actions_are_float32(id_):
  env = gym.make(id_)
  assert env.metadata['render_fps'] == 20 == 1 / env.unwrapped.dt
  assert env.action_space.dtype == np.float32
  np.testing.assert_array_equal(env.action_space.low, -1)
  np.testing.assert_array_equal(env.action_space.high, 1)
  env.reset(seed=0)
  env.step(env.action_space.sample())
  env.close()


def test_shimmys_own_metadata_is_left_alone():
  before = dict(dm_control_compatibility.DmControlCompatibilityV0.metadata)
  gym.make('locogen/AntGoto-v0').close()
  assert dm_control_compatibility.DmControlCompatibilityV0.metadata == before


def test_unknown_render_mode_names_the_valid_ones():
  with pytest.raises(ValueError, match="'rgb_array'.*'multi_camera'"):
    gym_envs.make_env('locogen_ant', 'goto', render_mode='rgbarray')
  with pytest.warns(UserWarning), pytest.raises(ValueError, match='valid modes'):
    gym.make('locogen/AntGoto-v0', render_mode='rgbarray')


@pytest.mark.skipif(not sys.platform.startswith('linux'),
                    reason='Elsewhere there is no display variable to take away.')
def test_human_rendering_without_a_display_raises_instead_of_aborting():
  env = {key: value for key, value in os.environ.items()
         if key not in ('DISPLAY', 'WAYLAND_DISPLAY')}
  report = _python(
      'import json\n'
      'import gymnasium as gym\n'
      'import locogen_suite\n'
      'from locogen_suite import display\n'
      'try:\n'
      '  env = gym.make("locogen/AntGoto-v0", render_mode="human")\n'
      '  env.reset(seed=0)\n'
      '  env.step(env.action_space.sample())\n'
      '  error = None\n'
      'except display.NoDisplayError as e:\n'
      '  error = str(e)\n'
      'print(json.dumps(error))\n', env=env)
  assert report is not None and "render_mode='rgb_array'" in report and 'display' in report


def test_no_display_error_is_a_runtime_error():
  assert issubclass(display.NoDisplayError, RuntimeError)


def test_sb3_accepts_the_action_space_without_a_dtype_warning():
  pytest.importorskip('stable_baselines3')
  from stable_baselines3.common import env_checker  # pylint: disable=g-import-not-at-top
  env = gym.make('locogen/AntWalkPosX-v0')
  with warnings.catch_warnings(record=True) as record:
    warnings.simplefilter('always')
    env_checker.check_env(env.unwrapped, warn=True, skip_render_check=True)
  # SB3 recommends float32 for any other Box action dtype.
  assert not [w for w in record if 'action space has dtype' in str(w.message)]
