"""What compare.py runs: a policy file, or the sampling planner, which has no file.

Both give `policy_for(env)`, the `policy(time_step) -> action` for one episode in `env`, and a
`digest` that `--reuse` keys saved results on. A file's digest is its SHA-256; the planner's
covers its options and its source, so that a change to either reruns its rows. Controllers are
small frozen dataclasses, so they cross to compare's worker processes as what they are.
"""

import dataclasses
import hashlib
import json
import os

from agents import policies


@dataclasses.dataclass(frozen=True)
class FileController:
  """A policy file, loaded once per process."""
  path: str

  @property
  def source(self):
    return self.path

  @property
  def digest(self):
    return policies.sha256(self.path)

  def load(self):
    import torch  # pylint: disable=g-import-not-at-top
    torch.set_num_threads(1)  # Small networks: extra threads only contend with the other workers.
    return policies.load_policy(self.path)

  def policy_for(self, env, loaded=None):
    del env  # A network reads only the time step.
    return loaded if loaded is not None else self.load()

  def metadata(self):
    return self.load().metadata

  def wrappers(self):
    return policies.wrappers(self.load())


@dataclasses.dataclass(frozen=True)
class GoalVelocityController(FileController):
  """A walker's policy file on goto through `policies.GoalVelocity`: commanded towards the goal
  at full speed, slowing in proportion within `slow_distance` metres, with a zero command
  within `stop_radius` (distill_seeded's start, 1 m and 0 m, which the rule that names the rough
  ground's levels runs)."""
  slow_distance: float = 1.0
  stop_radius: float = 0.0

  @property
  def source(self):
    return (f'{self.path} through GoalVelocity (slow within {self.slow_distance:g} m, stop '
            f'within {self.stop_radius:g} m)')

  @property
  def digest(self):
    return hashlib.sha256(f'{policies.sha256(self.path)} {self.slow_distance!r} '
                          f'{self.stop_radius!r}'.encode()).hexdigest()

  def load(self):
    policy = super().load()
    # The walker's own file may run it on goto through another wrapper (StopAtGoal): peeled.
    while isinstance(policy, (policies.StopAtGoal, policies.GoalVelocity)):
      policy = policy.policy
    return policies.GoalVelocity(policy, self.stop_radius, self.slow_distance)


@dataclasses.dataclass(frozen=True)
class PlannerController:
  """The sampling planner (agents/planning/planner.py), built afresh for each episode.

  `options` is the `--mpc` text of evaluate.py ('preset=responsive,num_samples=64'); `nthread`
  its rollout threads, one per core left to each of compare's worker processes.
  """
  options: str = ''
  nthread: int = 2

  @property
  def source(self):
    return 'planner' + (f' ({self.options})' if self.options else '')

  @property
  def digest(self):
    from agents.planning import planner  # pylint: disable=g-import-not-at-top
    with open(planner.__file__, 'rb') as f:
      code = f.read()
    return hashlib.sha256(code + json.dumps(self.config(), sort_keys=True).encode()).hexdigest()

  def config(self):
    """The planner's settings as a dict (its preset and options resolved)."""
    from agents.planning import planner  # pylint: disable=g-import-not-at-top
    options = dict({'nthread': self.nthread}, **planner.parse_options(self.options))
    return dataclasses.asdict(planner.make_config(**options))

  def load(self):
    self.config()  # Checks the options up front, before any episode runs.
    return None

  def policy_for(self, env, loaded=None):
    del loaded
    from agents.planning import planner  # pylint: disable=g-import-not-at-top
    return planner.MPCPolicy(env, planner.PlannerConfig(**self.config()))

  def metadata(self):
    return {}

  def wrappers(self):
    return []


def planner_threads(workers):
  """Rollout threads per compare worker: the cores shared out, at least one."""
  return max(1, (os.cpu_count() or 1) // max(workers, 1))
