"""Saved policies, and `load_policy`, which turns one into `policy(time_step) -> action`.

A policy file holds only tensors and plain values (network config, weights, normaliser, and
metadata such as the task it was trained on), so it loads with `torch.load(weights_only=True)` and
needs no other object from the training run. The returned callable has exactly the signature
`dm_control.viewer.launch(env, policy=...)` expects.
"""

import numpy as np
import torch

from agents import checkpointing
from agents import networks

FORMAT = 'locogen-policy'
VERSION = 1


def save_policy(path, policy, metadata=None):
  """Writes a GaussianPolicy, with what is needed to rebuild it, to `path` atomically."""
  checkpointing.save({'format': FORMAT, 'version': VERSION, 'kind': 'gaussian',
                      'network_config': policy.config.to_dict(),
                      'state_dict': policy.state_dict(), 'metadata': dict(metadata or {})}, path)


class PolicyFunction:
  """A deterministic policy: `time_step -> action` (a float64 numpy array within [-1, 1])."""

  def __init__(self, policy, metadata):
    self.policy = policy.eval()
    self.metadata = metadata
    self.obs_keys = policy.config.obs_keys

  @torch.no_grad()
  def actions(self, observation):
    """Deterministic actions for an observation dict (batched or not)."""
    flat = torch.from_numpy(networks.flatten_observation(observation, self.obs_keys))
    return np.clip(self.policy(flat).numpy().astype(np.float64), -1.0, 1.0)

  def __call__(self, time_step):
    return self.actions(time_step.observation)


def load_policy(path):
  """Loads a policy file written by `save_policy`; returns a `PolicyFunction`."""
  state = checkpointing.load(path)
  if not isinstance(state, dict) or state.get('format') != FORMAT:
    raise checkpointing.CheckpointError(f'{path!r} is not a locogen policy file.')
  if state.get('version') != VERSION or state.get('kind') != 'gaussian':
    raise checkpointing.CheckpointError(
        f'{path!r} has version {state.get("version")!r} and kind {state.get("kind")!r}; this '
        f'locogen reads version {VERSION} gaussian policies.')
  try:
    policy = networks.GaussianPolicy(networks.NetworkConfig.from_dict(state['network_config']))
    policy.load_state_dict(state['state_dict'])
  except (KeyError, TypeError, RuntimeError) as e:
    raise checkpointing.CheckpointError(f'{path!r} does not match its network config: {e}') from e
  return PolicyFunction(policy, state.get('metadata', {}))
