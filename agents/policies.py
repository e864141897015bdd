"""Policy files, and `load_policy`, which turns one into `policy(time_step) -> action`.

A policy file holds only tensors and plain values (format, version, kind, and the kind's
contents, with metadata such as the task it was trained on), so it loads with
`torch.load(weights_only=True)` and needs no other object from the training run. The returned
callable has exactly the signature `dm_control.viewer.launch(env, policy=...)` expects.

This module reads the 'gaussian' kind (one MLP policy: a primitive, a flat policy or a
command-conditioned general policy) itself; the methods that write other kinds register their
loaders (`agents/registry.py`). A file that references other policy files (a selector's
primitives) names each by its path relative to itself, with its SHA-256, so that a replaced
primitive is refused instead of silently driving a selector trained on another.
"""

import hashlib
import os

import numpy as np
import torch

from agents import checkpointing
from agents import networks
from agents import observations
from agents import registry

FORMAT = 'locogen-policy'
VERSION = 1
GAUSSIAN = 'gaussian'


def save(path, kind, **contents):
  """Writes a policy file of `kind` atomically."""
  checkpointing.save(dict(format=FORMAT, version=VERSION, kind=kind, **contents), path)


def save_policy(path, policy, metadata=None, stop_at_goal=None):
  """Writes a GaussianPolicy, with what is needed to rebuild it, to `path` atomically.

  `stop_at_goal`, a radius, records that the policy walks along a unit heading command and is
  run on goto through `StopAtGoal` with that radius.
  """
  metadata = dict(metadata or {})
  if stop_at_goal is not None:
    metadata.update(command='direction', stop_radius=float(stop_at_goal))
  save(path, GAUSSIAN, network_config=policy.config.to_dict(), state_dict=policy.state_dict(),
       metadata=metadata)


def sha256(path):
  with open(path, 'rb') as f:
    return hashlib.sha256(f.read()).hexdigest()


def references(path, policy_paths):
  """[{task, path relative to the file at `path`, sha256}] for `{task: policy path}`."""
  folder = os.path.dirname(os.path.abspath(path))
  return [{'task': task, 'path': os.path.relpath(os.path.abspath(p), folder), 'sha256': sha256(p)}
          for task, p in policy_paths.items()]


def load_references(path, referenced):
  """`{task: policy}` for the `references` stored in the file at `path`, checked by SHA-256."""
  folder = os.path.dirname(os.path.abspath(path))
  loaded = {}
  for reference in referenced:
    primitive = os.path.join(folder, reference['path'])
    if not os.path.isfile(primitive):  # Copied elsewhere with its primitives beside it.
      primitive = os.path.join(folder, os.path.basename(reference['path']))
    if not os.path.isfile(primitive):
      raise checkpointing.CheckpointError(
          f'{path!r} needs primitive {reference["path"]!r} (relative to it, or beside it), '
          'which is missing.')
    if sha256(primitive) != reference['sha256']:
      raise checkpointing.CheckpointError(
          f'{primitive!r} is not the primitive {path!r} was made with (its SHA-256 differs); '
          'retrain it with the current primitives.')
    loaded[reference['task']] = load_policy(primitive)
  return loaded


def primitive_paths(directory, tasks):
  """`{task: DIRECTORY/TASK.pt}`; raises ValueError naming any that are missing."""
  paths = {task: os.path.join(directory, f'{task}.pt') for task in tasks}
  missing = [p for p in paths.values() if not os.path.isfile(p)]
  if missing:
    raise ValueError(f'Missing primitive policies {missing}: train them with '
                     'agents/run.py --task=TASK, or point --primitives at their folder.')
  return paths


def build(path, state, module_class, **kwargs):
  """`module_class(config, **kwargs)` with the file's network config and weights, in eval mode."""
  try:
    module = module_class(networks.NetworkConfig.from_dict(state['network_config']), **kwargs)
    module.load_state_dict(state['state_dict'])
  except (KeyError, TypeError, ValueError, RuntimeError) as e:
    raise checkpointing.CheckpointError(f'{path!r} does not match its network config: {e}') from e
  return module.eval()


class PolicyFunction:
  """A deterministic policy: `time_step -> action` (a float64 numpy array within [-1, 1])."""

  def __init__(self, policy, metadata):
    self.policy = policy.eval()
    self.metadata = metadata
    self.obs_keys = policy.config.obs_keys
    self.action_size = policy.config.action_dim

  @torch.no_grad()
  def actions(self, observation):
    """Deterministic actions for an observation dict (batched or not)."""
    flat = torch.from_numpy(observations.flatten(observation, self.obs_keys))
    return np.clip(self.policy(flat).numpy().astype(np.float64), -1.0, 1.0)

  def __call__(self, time_step):
    return self.actions(time_step.observation)


class StopAtGoal:
  """Runs a policy that walks along a unit heading command on goto.

  It gives `policy` the unit vector to the goal as its command, and stands still (zero action)
  within `radius` of the goal: no such policy ever learned how to stop.
  """

  def __init__(self, policy, radius):
    self.policy = policy
    self.radius = float(radius)
    self.metadata = policy.metadata
    self._zero = np.zeros(policy.action_size)

  @property
  def label(self):
    return f'stop at goal ({self.radius:g} m)'

  def __call__(self, time_step):
    observation = time_step.observation
    command = np.asarray(observation['command'], np.float64)
    length = np.linalg.norm(command)
    if length <= self.radius:
      return self._zero.copy()
    return self.policy.actions(dict(observation, command=command / length))


def wrappers(policy):
  """The labels of the wrappers around a loaded policy, outermost first (for reports)."""
  labels = []
  while isinstance(policy, StopAtGoal):
    labels.append(policy.label)
    policy = policy.policy
  return labels


def _load_gaussian(path, state):
  metadata = state.get('metadata', {})
  policy = PolicyFunction(build(path, state, networks.GaussianPolicy), metadata)
  if metadata.get('command') == 'direction':
    return StopAtGoal(policy, metadata.get('stop_radius', 0.0))
  return policy


def load_policy(path):
  """Loads a policy file; returns `policy(time_step) -> action`."""
  state = checkpointing.load(path)
  if not isinstance(state, dict) or state.get('format') != FORMAT:
    raise checkpointing.CheckpointError(f'{path!r} is not a locogen policy file.')
  kind = state.get('kind')
  load = _load_gaussian if kind == GAUSSIAN else registry.policy_loader(kind)
  if state.get('version') != VERSION or load is None:
    raise checkpointing.CheckpointError(
        f'{path!r} has version {state.get("version")!r} and kind {kind!r}; this locogen reads '
        f'version {VERSION} files of kinds {[GAUSSIAN, *registry.policy_kinds()]}.')
  return load(path, state)
