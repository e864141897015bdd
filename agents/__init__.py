"""locogen's agents: an Acme-style actor/learner stack in PyTorch.

`load_policy(path)` returns `policy(time_step) -> action`, the signature
`dm_control.viewer.launch(env, policy=...)` takes, from a policy file or the name of a pretrained
controller (such as 'walk_flat'); `mpc_policy(env, **options)` returns one that
plans with a sampling-based planner at every call instead.
"""


def load_policy(path):
  """Loads a saved policy as a deterministic `policy(time_step) -> action` callable.

  `path` is a policy file, or the name of one in agents/pretrained ('walk_flat', 'walk_pos_x',
  ...), which resolves from any folder; a file at the path wins. Anything else raises
  `checkpointing.CheckpointError`, listing the pretrained names.
  """
  # Imported here so that environment worker processes, which import `agents` to unpickle their
  # factories, do not pay for importing torch.
  from agents import policies  # pylint: disable=g-import-not-at-top
  return policies.load_policy(policies.resolve(path))


def mpc_policy(env, **options):
  """Returns a planner for `env` as `policy(time_step) -> action`: see agents/planning/planner.py.

  It plans from `env.physics` (never stepping it) with the task's own reward. `options` are
  `preset`, `proposal`, `verbose`, `report_every` and the PlannerConfig fields, such as
  `horizon=0.5, num_samples=128`. Its `real_time_factor` and `summary()` report its speed, and
  `close()` stops its rollout threads.
  """
  from agents.planning import planner  # pylint: disable=g-import-not-at-top
  return planner.mpc_policy(env, **options)


__all__ = ['load_policy', 'mpc_policy']
