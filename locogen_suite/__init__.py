"""locogen's dm_control suite domains.

Importing this package adds its domains to `dm_control.suite`, so that
`dm_control.suite.load('locogen_ant', 'goto')` works like any stock domain. `load` and `ALL_TASKS`
here mirror dm_control.suite for locogen's own domains. `model_path` gives the shipped MJCF files,
and `locogen_suite.walkers.Ant` the robot as a composer walker for dm_control.locomotion.

Where Gymnasium is installed, importing this package also registers the Gymnasium ids of
`locogen_suite.gym_envs` (such as 'locogen/AntGoto-v0'), without importing Gymnasium itself.
"""

import importlib.resources
import importlib.util
import sys
import warnings

with warnings.catch_warnings():
  # Where MUJOCO_GL is unset, dm_control tries GLFW first, and GLFW warns in two lines at every
  # import when there is no X display (error 65550). Nothing here needs a display: headless
  # rendering takes MUJOCO_GL=egl (the command lines set it), and a viewer without a display says
  # so itself (display.require_display).
  warnings.filterwarnings('ignore', message=r'\(65550\)', module='glfw')
  from dm_control import suite as _dm_suite

from locogen_suite import locogen_ant
from locogen_suite.locogen_ant import GOAL_RADIUS
from locogen_suite.locogen_ant import HEADINGS

_DOMAINS = {'locogen_ant': locogen_ant}

# All (domain name, task name) pairs of locogen's domains.
ALL_TASKS = tuple((domain_name, task_name)
                  for domain_name, domain in sorted(_DOMAINS.items())
                  for task_name in domain.SUITE)

# A mapping from each domain name to a tuple of its task names.
TASKS_BY_DOMAIN = {domain_name: tuple(domain.SUITE) for domain_name, domain in _DOMAINS.items()}


def _register_with_dm_control():
  """Adds our domains to dm_control.suite's registry and rebuilds its derived task tuples.

  dm_control.suite has no public registration hook: its tuples are computed once from the private
  `_DOMAINS` dict when it is imported. We add to that dict and recompute them with its own
  `_get_tasks`, so every tag and subset stays consistent, without editing an installed file.
  """
  for name, module in _DOMAINS.items():
    existing = _dm_suite._DOMAINS.get(name)  # pylint: disable=protected-access
    if existing is not None and existing.__name__ != module.__name__:
      raise ImportError(f'dm_control.suite already has a domain named {name!r}, defined by '
                        f'{existing.__name__}; locogen_suite will not replace it.')
    _dm_suite._DOMAINS[name] = module  # pylint: disable=protected-access
  get_tasks = _dm_suite._get_tasks  # pylint: disable=protected-access
  _dm_suite.ALL_TASKS = get_tasks(tag=None)
  _dm_suite.BENCHMARKING = get_tasks('benchmarking')
  _dm_suite.EASY = get_tasks('easy')
  _dm_suite.HARD = get_tasks('hard')
  _dm_suite.EXTRA = tuple(sorted(set(_dm_suite.ALL_TASKS) - set(_dm_suite.BENCHMARKING)))
  _dm_suite.NO_REWARD_VIZ = get_tasks('no_reward_visualization')
  _dm_suite.REWARD_VIZ = tuple(sorted(set(_dm_suite.ALL_TASKS) - set(_dm_suite.NO_REWARD_VIZ)))
  _dm_suite.TASKS_BY_DOMAIN = _dm_suite._get_tasks_by_domain(  # pylint: disable=protected-access
      _dm_suite.ALL_TASKS)


_register_with_dm_control()

_MODELS = 'locogen_suite.models'


def model_names():
  """Returns the names of the shipped MJCF models, for `model_path`."""
  return sorted(entry.name[:-len('.xml')] for entry in importlib.resources.files(_MODELS).iterdir()
                if entry.name.endswith('.xml'))


def model_path(name):
  """Returns the path (a str) of a shipped MJCF model file.

  'locogen_ant' is the suite's model (the robot in its arena, with the goal); 'ant' is the robot
  alone, as `walkers.Ant` attaches it; 'locogen_arena' is the arena alone. Each loads by path with
  `mujoco.MjModel.from_xml_path` and `dm_control.mjcf.from_path`: the assets they include
  (./common/*.xml) are shipped beside them.

  Raises:
    ValueError: If there is no such model; the message lists the valid names.
  """
  names = model_names()
  if name not in names:
    raise ValueError(f'Unknown model {name!r}; valid models: {names}.')
  return str(importlib.resources.files(_MODELS).joinpath(f'{name}.xml'))


def load(domain_name, task_name, task_kwargs=None, environment_kwargs=None,
         visualize_reward=False):
  """Returns a locogen environment, as `dm_control.suite.load` does for stock domains.

  Args:
    domain_name: A locogen domain, such as 'locogen_ant'.
    task_name: One of the domain's tasks, such as 'goto'.
    task_kwargs: Optional dict of keyword arguments for the task (for example `random`).
    environment_kwargs: Optional dict of keyword arguments for `control.Environment`.
    visualize_reward: If True, colours in rendered frames show the reward.

  Raises:
    ValueError: If the domain or task does not exist; the message lists the valid names.
  """
  if domain_name not in _DOMAINS:
    raise ValueError(f'Unknown domain {domain_name!r}; valid domains: {sorted(_DOMAINS)}.')
  domain = _DOMAINS[domain_name]
  if task_name not in domain.SUITE:
    raise ValueError(f'Unknown task {task_name!r} in domain {domain_name!r}; valid tasks: '
                     f'{list(domain.SUITE)}.')
  task_kwargs = dict(task_kwargs or {})
  if environment_kwargs is not None:
    task_kwargs['environment_kwargs'] = environment_kwargs
  env = domain.SUITE[task_name](**task_kwargs)
  env.task.visualize_reward = visualize_reward
  return env


class _RegisterGymnasiumIds:
  """A `sys.meta_path` finder that registers our Gymnasium ids once `gymnasium` has been imported.

  Gymnasium >= 1.0 has no plugin loading, so a package registers its ids when it is imported (as
  ale_py and gymnasium_robotics do). Importing Gymnasium here would cost every `import
  locogen_suite` about 40 ms, and Gymnasium is an optional extra. So this finder lets the other
  finders find gymnasium, and wraps its loader to register the ids after gymnasium's module has
  run. It removes itself on its first use.
  """

  def find_spec(self, name, path=None, target=None):
    del path, target  # Unused: a top-level name.
    if name != 'gymnasium' or self not in sys.meta_path:
      return None
    sys.meta_path.remove(self)
    spec = importlib.util.find_spec(name)
    if spec is not None and spec.loader is not None:
      spec.loader = _RegisteringLoader(spec.loader)
    return spec


class _RegisteringLoader:
  """Runs gymnasium's own loader, then registers our ids."""

  def __init__(self, loader):
    self._loader = loader

  def __getattr__(self, name):  # Anything else a loader offers: the real loader's.
    return getattr(self._loader, name)

  def create_module(self, spec):
    return self._loader.create_module(spec)

  def exec_module(self, module):
    # gymnasium sees its real loader (resource readers and the like ask it).
    module.__loader__ = module.__spec__.loader = self._loader
    self._loader.exec_module(module)
    _register_gymnasium_ids()


def _register_gymnasium_ids():
  try:
    from locogen_suite import gym_envs  # pylint: disable=g-import-not-at-top
    gym_envs.register_envs()
  except Exception as e:  # pylint: disable=broad-except
    # An optional extra, broken, must not break `import gymnasium`.
    warnings.warn(f'locogen_suite could not register its Gymnasium ids: {e!r}', stacklevel=2)


# Last, so that gym_envs finds this package complete. (A None entry marks a module as absent.)
if sys.modules.get('gymnasium') is not None:
  _register_gymnasium_ids()
elif not any(isinstance(finder, _RegisterGymnasiumIds) for finder in sys.meta_path):
  sys.meta_path.insert(0, _RegisterGymnasiumIds())
