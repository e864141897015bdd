"""locogen_suite/gym_envs.py: the Gymnasium ids it registers through Shimmy, and
`import locogen_suite` registering them, lazily; render rate, modes and action dtype.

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
from gymnasium.utils import env_checker
from shimmy import dm_control_compatibility

import locogen_suite
from locogen_suite import gym_envs

_ZERO = np.zeros(8)


def _run_episode(env, seed, actions=None):
  """Returns the observations, rewards and end flags of one episode."""
  obs, _ = env.reset(seed=seed)
  observations, rewards = [obs], []
  for t in range(10_000):
    action = _ZERO if actions is None else actions[t]
    obs, reward, terminated, truncated, _ = env.step(action)
    observations.append(obs)
    rewards.append(reward)
    if terminated or truncated:
      return observations, rewards, terminated, truncated
  raise AssertionError('The episode did not end.')


def _assert_same_observations(first, second):
  assert len(first) == len(second)
  for a, b in zip(first, second):
    assert a.keys() == b.keys()
    for key in a:
      np.testing.assert_array_equal(a[key], b[key])


def test_every_task_has_an_id():
  assert len(gym_envs.ENV_IDS) == len(locogen_suite.ALL_TASKS)
  for id_ in gym_envs.ENV_IDS:
    assert id_ in gym.registry
  for id_ in ('locogen/AntWalk-v0', 'locogen/AntWalkPosX-v0', 'locogen/AntWalkNegX-v0',
              'locogen/AntWalkPosY-v0', 'locogen/AntWalkNegY-v0', 'locogen/AntGoto-v0'):
    assert id_ in gym_envs.ENV_IDS


def test_register_envs_again_is_silent():
  before = dict(gym.registry)
  with warnings.catch_warnings():
    warnings.simplefilter('error')
    gym_envs.register_envs()
  assert dict(gym.registry) == before


def test_make_without_importing_locogen_first():
  # Gymnasium 1.x has no plugin loading: the id names the module that registers it.
  code = ('import sys; import gymnasium as gym; '
          'assert "locogen_suite" not in sys.modules; '
          'env = gym.make("locogen_suite.gym_envs:locogen/AntGoto-v0"); '
          'obs, _ = env.reset(seed=0); env.step(env.action_space.sample()); '
          'print(sorted(obs))')
  result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, check=False)
  assert result.returncode == 0, result.stderr
  assert "'command'" in result.stdout


# dm_control's observation specs are unbounded, which check_env warns about.
@pytest.mark.filterwarnings('ignore:.*infinity:UserWarning')
@pytest.mark.parametrize('id_', ['locogen/AntGoto-v0', 'locogen/AntWalkPosX-v0'])
def test_check_env(id_):
  env = gym.make(id_)
  # The render check would open a 'human' window; rendering is tested below.
  env_checker.check_env(env.unwrapped, skip_render_check=True)
  env.close()


def test_make_kwargs_reach_the_task():
  env = gym.make('locogen/AntGoto-v0', goal=(3, 0))
  env.reset(seed=0)
  np.testing.assert_array_equal(env.unwrapped.physics.goal_position(), [3, 0])


@pytest.mark.skipif(os.environ.get('MUJOCO_GL') == 'disable', reason='Rendering is switched off.')
def test_render_mode_and_kwargs_reach_shimmy():
  env = gym.make('locogen/AntGoto-v0', render_mode='rgb_array',
                 render_kwargs={'width': 32, 'height': 24})
  env.reset(seed=0)
  assert env.unwrapped.render_mode == 'rgb_array'
  assert env.render().shape == (24, 32, 3)
  env.close()


def test_seeded_resets_are_reproducible():
  env = gym.make('locogen/AntGoto-v0', time_limit=1)
  actions = np.random.RandomState(0).uniform(-1, 1, size=(20, 8))
  first = _run_episode(env, seed=7, actions=actions)
  # A second env: the same seed must not depend on what ran before.
  other = gym.make('locogen/AntGoto-v0', time_limit=1)
  other.reset(seed=1)
  second = _run_episode(other, seed=7, actions=actions)
  _assert_same_observations(first[0], second[0])
  assert first[1:] == second[1:]
  third, _ = env.reset(seed=8)
  assert not np.array_equal(third['joint_angles'], first[0][0]['joint_angles'])


@pytest.mark.parametrize('id_,steps', [('locogen/AntWalkPosX-v0', 200),
                                       ('locogen/AntGoto-v0', 300)])
def test_time_limit_is_truncation(id_, steps):
  env = gym.make(id_)
  # dm_control's own time limit ends the episode; there is no second one in the spec.
  assert env.spec.max_episode_steps is None
  observations, _, terminated, truncated = _run_episode(env, seed=0)
  assert len(observations) - 1 == steps
  assert truncated and not terminated


def test_time_limit_kwarg_sets_episode_length():
  env = gym.make('locogen/AntWalkPosX-v0', time_limit=1)
  observations, _, terminated, truncated = _run_episode(env, seed=0)
  assert len(observations) - 1 == 20  # 1 s at 0.05 s a step.
  assert truncated and not terminated


def test_fall_is_termination():
  env = gym.make('locogen/AntWalkPosX-v0')
  env.reset(seed=0)
  physics = env.unwrapped.physics
  with physics.reset_context():
    physics.data.qpos[2] = 0.75
    physics.data.qpos[3:7] = 0, 1, 0, 0  # Half a turn about x: upside down.
  _, _, terminated, truncated, info = env.step(_ZERO)
  assert terminated and not truncated
  assert info['timestep.discount'] == 0


def test_stable_baselines3_ppo_trains_on_the_env():
  # That SB3 runs on the env, not that it learns to walk: that takes millions of steps, and a
  # few hundred show no trend, not even in the critic's loss (benchmarks/train_speed.py trains
  # SB3 for real). It checks what can break here: SB3's checker accepts the env, PPO's rollout
  # holds the env's real rewards, its update changes the weights, and the model acts in range.
  sb3 = pytest.importorskip('stable_baselines3')
  import torch  # pylint: disable=g-import-not-at-top
  from stable_baselines3.common import env_checker as sb3_checker  # pylint: disable=g-import-not-at-top
  env = gym.make('locogen/AntWalkPosX-v0')
  with warnings.catch_warnings():
    warnings.simplefilter('error', UserWarning)  # SB3 warns of what it handles badly: none.
    sb3_checker.check_env(env, warn=True)
  model = sb3.PPO('MultiInputPolicy', env, n_steps=64, batch_size=32, n_epochs=1, seed=0,
                  device='cpu')
  before = [parameter.detach().clone() for parameter in model.policy.parameters()]
  model.learn(total_timesteps=128)
  assert model.num_timesteps == 128
  assert any(not torch.equal(old, new) for old, new in zip(before, model.policy.parameters()))
  rewards = model.rollout_buffer.rewards
  assert np.all((rewards >= 0) & (rewards <= 1))  # The tasks' rewards lie in [0, 1]...
  assert rewards.std() > 0.01  # ... and vary with what the ant does.
  action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
  assert action.shape == (8,) and np.all(np.abs(action) <= 1)


# ---------------------------------------------------------------------------------------------
# Registration at `import locogen_suite`, in fresh interpreters.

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


# ---------------------------------------------------------------------------------------------
# Render rate, modes and action dtype.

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


def test_sb3_accepts_the_action_space_without_a_dtype_warning():
  pytest.importorskip('stable_baselines3')
  from stable_baselines3.common import env_checker  # pylint: disable=g-import-not-at-top
  env = gym.make('locogen/AntWalkPosX-v0')
  with warnings.catch_warnings(record=True) as record:
    warnings.simplefilter('always')
    env_checker.check_env(env.unwrapped, warn=True, skip_render_check=True)
  # SB3 recommends float32 for any other Box action dtype.
  assert not [w for w in record if 'action space has dtype' in str(w.message)]
