"""`Builder`: what a learning method makes for a run, after Acme's builders.

A learning method declares `builder(config) -> Builder`: its learner and adder, its actor, its
environments where they are not the run's own task, and its policy file. `training.run_builder`
puts the parts together the same way for every such method: the batched environments, the
network of the task's observations, the learner, the loop with its checkpoints and logs, the
policy file. A phased method (block_alternate's cycles, distill's planner labels) declares a
`phased.Learner` instead, which `phased.run_phases` runs; steer, which learns nothing, declares
`procedure(config, run, progress)`.
"""

import dataclasses
from typing import Any, Callable, Optional

from agents.envs import environments


@dataclasses.dataclass(frozen=True)
class Builder:
  """The parts of one learning method's run.

  Attributes:
    settings: The learner's settings (a dataclass), with the run's overrides: what a
      checkpoint's description records of the learner.
    make_learner: `(network_config, control_steps_per_step) -> (learner, adder)`.
    make_agent: `(learner, adder, action_spec, run) -> (on_update -> agent)`, the actor that
      feeds the learner (`training.on_policy_agent` when None).
    save_policy: `(path, policy, metadata) -> None`, the policy file (a Gaussian one when None,
      run through StopAtGoal on goto where it walks along a unit heading).
    make_environment: `index -> environment`; None for the run's own task.
    task_kwargs: The arguments of the run's own task, where the method sets some (takeover's
      heading turns); None for the config's.
    info: `env -> dict` of the batch's info (the speed along the command).
    keys: The policy's observation keys; None for the task's.
    act_every: Control steps each action is held for (a selector's choice); None for one.
    network: `network_config -> network_config`, where the method sets its own layers.
    describe: `settings -> dict`: what a checkpoint records of the learner, beside the task
      and the network.
    num_threads: torch's threads for the updates.
    stage_at: `control steps -> stage index` of the task's curriculum (the joystick's), which
      the loop moves the environments on along as the run passes each stage's start; None for
      a task without one.
  """
  settings: Any
  make_learner: Callable
  make_agent: Optional[Callable] = None
  save_policy: Optional[Callable] = None
  make_environment: Optional[Callable] = None
  task_kwargs: Optional[dict] = None
  info: Optional[Callable] = environments.command_velocity
  keys: Optional[tuple] = None
  act_every: Optional[int] = None
  network: Optional[Callable] = None
  describe: Optional[Callable] = None
  num_threads: int = 1
  stage_at: Optional[Callable] = None
