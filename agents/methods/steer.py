"""`steer`: a scripted controller over the walking primitives, with no learning.

It walks with the primitive whose heading is closest to the goal's direction, and does nothing
(zero action) inside the goal radius (`policies.steer`, its policy and file). It is the reference
that shows what learning adds.
"""

from agents import policies
from agents.envs import environments
from agents.policies import primitives

NAME = 'steer'
HELP = 'scripted: the primitive closest to the goal\'s direction (no training)'
TASKS = ('goto', 'walk')
PRESET = {}
CONTROLLERS = {'steer': 'goto_steer.pt'}


def procedure(config, run, progress=True):
  """Nothing to learn: writes the controller's file, with the goto task's goal radius."""
  del progress
  facts = environments.task_facts(config.domain, 'goto')
  policies.steer.save(
      run.policy_path, policies.primitive_paths(config.primitives, primitives.PRIMITIVE_TASKS),
      goal_radius=facts.goal_radius, metadata={'task': config.task, 'agent': NAME})
  return run.policy_path
