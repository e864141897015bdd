"""Gymnasium ids for locogen's tasks, made with Shimmy's dm_control wrapper.

Every (domain, task) pair in `locogen_suite.ALL_TASKS` gets an id such as `locogen/AntGoto-v0` or
`locogen/AntWalkPosX-v0`. Keyword arguments to `gym.make` other than `render_mode` and
`render_kwargs` (Shimmy's width, height and camera_id) go to the task factory:

  env = gym.make('locogen_suite.gym_envs:locogen/AntGoto-v0', goal=(3, 0))

Gymnasium 1.0 removed the plugin system that read the `gymnasium.envs` entry point in setup.py,
so the ids exist once this module is imported: either name it before the id, as above, or
`import locogen_suite.gym_envs` before `gym.make('locogen/AntGoto-v0')`.

Episodes end where dm_control ends them, with no TimeLimit wrapper. The task's `time_limit`
(200 steps for walk tasks and 300 for goto, by default) ends an episode with discount 1, which
Shimmy reports as truncated. A fall or a diverged simulation ends it with discount 0, which Shimmy
reports as terminated. Passing `time_limit=` to `gym.make` therefore changes the episode length.
`env.reset(seed=s)` seeds the task's random state, so a seed gives the same episode.

`import locogen_suite` itself never imports this module: gymnasium is the optional extra 'gym'.
"""

import gymnasium as gym
from shimmy import dm_control_compatibility

import locogen_suite

_NAMESPACE = 'locogen'
_VERSION = 0
_ENTRY_POINT = f'{__name__}:make_env'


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
  """Returns a locogen task as a Gymnasium environment; `gym.make` calls this.

  Args:
    domain_name: A locogen domain, such as 'locogen_ant'.
    task_name: One of its tasks, such as 'goto'.
    render_mode: None or one of Shimmy's modes: 'rgb_array', 'depth_array', 'multi_camera',
      'human'.
    render_kwargs: Optional dict for `physics.render`, such as width, height and camera_id.
    **task_kwargs: Keyword arguments for the task factory, such as `goal` or `time_limit`.
  """
  env = locogen_suite.load(domain_name, task_name, task_kwargs=task_kwargs)
  return dm_control_compatibility.DmControlCompatibilityV0(
      env, render_mode=render_mode, render_kwargs=render_kwargs)


# gym.make reads an entry point's render modes from its `metadata`: with them it can also serve
# 'rgb_array_list' by wrapping 'rgb_array' in RenderCollection.
make_env.metadata = dm_control_compatibility.DmControlCompatibilityV0.metadata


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
