"""Environment factories for training runs: small, picklable and free of torch, because every
worker process imports this module to build its environments."""

import locogen_suite


def make_environment(domain, task, task_kwargs, seed, index):
  """Builds environment `index` of a run, seeded from the run's seed and its index."""
  kwargs = dict(task_kwargs, random=seed * 10_007 + index)
  return locogen_suite.load(domain, task, task_kwargs=kwargs)


def command_velocity(environment):
  """Speed along the command and sideways drift (m/s), for progress reports."""
  along, across = environment.task.command_velocity(environment.physics)
  return {'speed': along, 'drift': abs(across)}


def default_observation_keys(task, observation_spec):
  """All observations; fixed-heading primitives leave out the command, so that they run
  unchanged inside other tasks (where the command means something else)."""
  keys = tuple(observation_spec)
  if task.startswith('walk_'):
    keys = tuple(k for k in keys if k != 'command')
  return keys


def make_selector_environment(domain, task, task_kwargs, seed, primitives, act_every, index):
  """Environment `index` wrapped so that its action selects and scales one of `primitives`."""
  from agents import primitives as primitives_lib  # pylint: disable=g-import-not-at-top
  return primitives_lib.SelectorEnvironment(
      make_environment(domain, task, task_kwargs, seed, index), primitives, act_every)


def selector_info(environment):
  """`command_velocity`, and the control steps the last selector action took."""
  return dict(command_velocity(environment), control_steps=environment.control_steps)
