"""Environment factories for training runs: small, picklable and free of torch, because every
worker process imports this module to build its environments."""

import dataclasses

import locogen_suite


def make_environment(domain, task, task_kwargs, seed, index):
  """Builds environment `index` of a run, seeded from the run's seed and its index."""
  kwargs = dict(task_kwargs, random=seed * 10_007 + index)
  return locogen_suite.load(domain, task, task_kwargs=kwargs)


def command_velocity(environment):
  """Speed along the command and sideways drift (m/s), for progress reports."""
  along, across = environment.task.command_velocity(environment.physics)
  return {'speed': along, 'drift': abs(across)}


@dataclasses.dataclass(frozen=True)
class TaskFacts:
  """What agents need to know of a task, read from the task itself (see `task_facts`)."""
  command: str  # What the `command` observation holds: 'heading', 'goal' or 'velocity'.
  fixed_heading: object  # The world heading of a fixed-heading walk task, else None.
  goal_radius: object  # The success radius of a goal task, else None.
  control_timestep: float  # Seconds per agent step.


def task_facts(domain, task, task_kwargs=None):
  """The TaskFacts of `domain`/`task`, read off one environment built for the purpose."""
  environment = locogen_suite.load(domain, task, task_kwargs=dict(task_kwargs or {}, random=0))
  facts = TaskFacts(command=environment.task.COMMAND,
                    fixed_heading=environment.task.fixed_heading,
                    goal_radius=environment.task.goal_radius,
                    control_timestep=environment.control_timestep())
  environment.close()
  return facts


def observation_keys(facts, observation_spec):
  """All observations; a fixed-heading task leaves out the command, so that its policy (a
  primitive) runs unchanged inside other tasks, where the command means something else.

  A velocity command sees the torso's tilt (`observations.torso_gravity`) in place of its whole
  orientation: its command is egocentric, so the world's yaw tells it nothing, and without it
  what the policy learns along one world heading holds along all of them.
  """
  keys = tuple(observation_spec)
  if facts.fixed_heading is not None:
    keys = tuple(k for k in keys if k != 'command')
  if facts.command == 'velocity':
    keys = tuple('torso_gravity' if k == 'torso_orientation' else k for k in keys)
  return keys
