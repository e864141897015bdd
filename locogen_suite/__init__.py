"""locogen's dm_control suite domains.

Importing this package adds its domains to `dm_control.suite`, so that
`dm_control.suite.load('locogen_ant', 'goto')` works like any stock domain. `load` and `ALL_TASKS`
here mirror dm_control.suite for locogen's own domains.
"""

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
