"""Gymnasium ids for locogen's tasks, made with Shimmy's dm_control wrapper.

Every (domain, task) pair in `locogen_suite.ALL_TASKS` gets an id such as `locogen/AntGoto-v0` or
`locogen/AntWalkPosX-v0`. `import locogen_suite` registers them, as Gymnasium >= 1.0 expects of a
package: at once if gymnasium is already imported, else when it is (so the import costs nothing
where Gymnasium is not used, and works where it is not installed). Keyword arguments to
`gym.make` other than `render_mode` and `render_kwargs` (Shimmy's width, height and camera_id) go
to the task factory:

  import gymnasium as gym
  import locogen_suite
  gym.register_envs(locogen_suite)  # A no-op that tells linters the import is used.
  env = gym.make('locogen/AntGoto-v0', goal=(3, 0))

Naming this module in the id, `gym.make('locogen_suite.gym_envs:locogen/AntGoto-v0')`, imports it
and so works without the import.

Episodes end where dm_control ends them, with no TimeLimit wrapper. The task's `time_limit`
(200 steps for walk tasks and 300 for goto, by default) ends an episode with discount 1, which
Shimmy reports as truncated. A fall or a diverged simulation ends it with discount 0, which Shimmy
reports as terminated. Passing `time_limit=` to `gym.make` therefore changes the episode length.
`env.reset(seed=s)` seeds the task's random state, so a seed gives the same episode.

The environment is `LocogenEnv`, Shimmy's `DmControlCompatibilityV0` with these changes, made in
its constructor (which Shimmy's pickling runs again, so an unpickled environment has them too):
  - `metadata['render_fps']` is the control rate, 20 for the Ant, so that recorded videos play at
    the right speed. Shimmy 2.x sets it to 1000 * control_timestep (50), in its class's dict.
  - The action space is float32, as Stable-Baselines3 and most Gymnasium code expect. Shimmy
    passes actions to dm_control unchanged, and the task reads them as float64, so this needs no
    action wrapper. Observations stay float64, as dm_control makes them.
  - `render_mode='human'` where no window can be opened raises `display.NoDisplayError` instead
    of aborting the process inside GLFW, and an unknown render mode raises ValueError naming the
    valid ones.
Shimmy is imported when the first environment is made: it costs about 150 ms, which registering
the ids on `import gymnasium` should not.
"""

import functools
import math

import gymnasium as gym
import numpy as np

import locogen_suite

_NAMESPACE = 'locogen'
_VERSION = 0
_ENTRY_POINT = f'{__name__}:make_env'

# Shimmy's render modes (tests check them against its own list). gym.make also serves MODE_list
# for each of them, by collecting frames in a RenderCollection wrapper.
RENDER_MODES = ('human', 'rgb_array', 'depth_array', 'multi_camera')


def _camel_case(name):
  return ''.join(part.capitalize() for part in name.split('_'))


def env_id(domain_name, task_name):
  """Returns the Gymnasium id of a task, e.g. ('locogen_ant', 'walk_pos_x') -> AntWalkPosX."""
  # The namespace already says locogen, so the domain's own prefix is dropped.
  domain = _camel_case(domain_name.removeprefix(f'{_NAMESPACE}_'))
  return f'{_NAMESPACE}/{domain}{_camel_case(task_name)}-v{_VERSION}'


# The Gymnasium id of every locogen task, in the order of `locogen_suite.ALL_TASKS`.
ENV_IDS = tuple(env_id(domain_name, task_name)
                for domain_name, task_name in locogen_suite.ALL_TASKS)


def make_env(domain_name, task_name, render_mode=None, render_kwargs=None, **task_kwargs):
  """Returns a locogen task as a Gymnasium environment (a `LocogenEnv`); `gym.make` calls this.

  Args:
    domain_name: A locogen domain, such as 'locogen_ant'.
    task_name: One of its tasks, such as 'goto'.
    render_mode: None or one of `RENDER_MODES`: 'human', 'rgb_array', 'depth_array',
      'multi_camera'.
    render_kwargs: Optional dict for `physics.render`, such as width, height and camera_id.
    **task_kwargs: Keyword arguments for the task factory, such as `goal` or `time_limit`.

  Raises:
    ValueError: For an unknown render mode.
    locogen_suite.display.NoDisplayError: For 'human' where no window can be opened.
  """
  env = locogen_suite.load(domain_name, task_name, task_kwargs=task_kwargs)
  return _environment_class()(env, render_mode=render_mode, render_kwargs=render_kwargs)


# gym.make reads an entry point's render modes from its `metadata`: with them it can also serve
# 'rgb_array_list' by wrapping 'rgb_array' in RenderCollection.
make_env.metadata = {'render_modes': list(RENDER_MODES)}


def _check_render_mode(render_mode):
  if render_mode is not None and render_mode not in RENDER_MODES:
    modes = ', '.join(map(repr, RENDER_MODES))
    raise ValueError(f'Unknown render_mode {render_mode!r}; valid modes: None, {modes} (and, '
                     "through gym.make, 'rgb_array_list' and 'depth_array_list').")
  if render_mode == 'human':
    from locogen_suite import display  # pylint: disable=g-import-not-at-top
    try:
      display.require_display()
    except display.NoDisplayError as e:
      raise display.NoDisplayError(
          f"render_mode='human' opens a window: {e} For frames without a window, use "
          "render_mode='rgb_array'.") from None


def _frames_per_second(control_timestep):
  fps = 1.0 / control_timestep
  return round(fps) if math.isclose(fps, round(fps)) else fps


@functools.cache
def _environment_class():
  """Returns `LocogenEnv`, defined on first use so that this module does not import Shimmy."""
  try:
    from shimmy import dm_control_compatibility  # pylint: disable=g-import-not-at-top
  except ImportError as e:
    raise ImportError("locogen's Gymnasium environments need Shimmy: pip install 'locogen[gym]'"
                      ) from e

  class LocogenEnv(dm_control_compatibility.DmControlCompatibilityV0):
    """Shimmy's Gymnasium environment for a locogen task, with the changes in the module's
    docstring."""

    def __init__(self, env, render_mode=None, render_kwargs=None):
      _check_render_mode(render_mode)
      # An instance attribute, set first: Shimmy writes render_fps into `self.metadata`, which
      # would otherwise be its class attribute, shared by every Shimmy environment.
      self.metadata = {'render_modes': list(RENDER_MODES), 'render_fps': None}
      super().__init__(env, render_mode=render_mode, render_kwargs=render_kwargs)
      self.metadata['render_fps'] = _frames_per_second(env.control_timestep())
      spec = env.action_spec()
      self.action_space = gym.spaces.Box(
          low=np.broadcast_to(spec.minimum, spec.shape).astype(np.float32),
          high=np.broadcast_to(spec.maximum, spec.shape).astype(np.float32), dtype=np.float32)

  # Pickle finds a class by its module and name; `__getattr__` below answers for the name.
  LocogenEnv.__qualname__ = 'LocogenEnv'
  LocogenEnv.__module__ = __name__
  return LocogenEnv


def __getattr__(name):
  # PEP 562: `gym_envs.LocogenEnv` (and unpickling one) builds the class on first use.
  if name == 'LocogenEnv':
    return _environment_class()
  raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def register_envs():
  """Registers every id in `ENV_IDS` with Gymnasium; calling it again does nothing."""
  for (domain_name, task_name), id_ in zip(locogen_suite.ALL_TASKS, ENV_IDS):
    # gym.register warns when it overrides an id, so ids already there are left alone.
    if id_ in gym.registry:
      continue
    # No max_episode_steps: a TimeLimit wrapper would be a second episode length, one that
    # ignores a `time_limit` passed to gym.make.
    gym.register(id_, entry_point=_ENTRY_POINT,
                 kwargs={'domain_name': domain_name, 'task_name': task_name})


register_envs()
