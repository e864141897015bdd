"""locogen's agents: an Acme-style actor/learner stack in PyTorch.

`load_policy(path)` returns `policy(time_step) -> action`, the signature
`dm_control.viewer.launch(env, policy=...)` takes.
"""


def load_policy(path):
  """Loads a saved policy as a deterministic `policy(time_step) -> action` callable."""
  # Imported here so that environment worker processes, which import `agents` to unpickle their
  # factories, do not pay for importing torch.
  from agents import policies  # pylint: disable=g-import-not-at-top
  return policies.load_policy(path)


__all__ = ['load_policy']
