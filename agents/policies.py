"""Saved policies, and `load_policy`, which turns one into `policy(time_step) -> action`.

A policy file holds only tensors and plain values (network config, weights, normaliser, and
metadata such as the task it was trained on), so it loads with `torch.load(weights_only=True)` and
needs no other object from the training run. The returned callable has exactly the signature
`dm_control.viewer.launch(env, policy=...)` expects.

Three kinds of file:
  gaussian: one MLP policy (a primitive, a flat policy, or a command-conditioned general policy).
  selector: a policy over the primitive files it names; they are loaded with it.
  steer:    the scripted controller over the primitive files it names.
A selector or steer file names its primitives by path relative to itself (or, once copied, beside
it), with their SHA-256, so that a replaced primitive is refused instead of silently driving a
selector trained on another.
"""

import hashlib
import os

import numpy as np
import torch

from agents import checkpointing
from agents import networks
from agents import primitives as primitives_lib
from agents import steer as steer_lib

FORMAT = 'locogen-policy'
VERSION = 1
KINDS = ('gaussian', 'selector', 'steer')


def _save(path, kind, **contents):
  checkpointing.save(dict(format=FORMAT, version=VERSION, kind=kind, **contents), path)


def save_policy(path, policy, metadata=None):
  """Writes a GaussianPolicy, with what is needed to rebuild it, to `path` atomically.

  metadata['command'] == 'direction' marks a general policy trained on unit heading commands: on
  goto it is given the unit vector to the goal, and stands still (zero action) within
  metadata['stop_radius'] of it.
  """
  _save(path, 'gaussian', network_config=policy.config.to_dict(),
        state_dict=policy.state_dict(), metadata=dict(metadata or {}))


def sha256(path):
  with open(path, 'rb') as f:
    return hashlib.sha256(f.read()).hexdigest()


def primitive_references(path, primitive_paths):
  """[{task, path relative to the file at `path`, sha256}] for `{task: primitive path}`."""
  folder = os.path.dirname(os.path.abspath(path))
  return [{'task': task, 'path': os.path.relpath(os.path.abspath(p), folder), 'sha256': sha256(p)}
          for task, p in primitive_paths.items()]


def save_selector(path, policy, primitive_paths, act_every, metadata=None):
  """Writes a trained HybridPolicy and references to the primitive files it selects among."""
  _save(path, 'selector', network_config=policy.config.to_dict(),
        state_dict=policy.state_dict(), act_every=int(act_every),
        primitives=primitive_references(path, primitive_paths), metadata=dict(metadata or {}))


def save_steer(path, primitive_paths, goal_radius, metadata=None):
  """Writes the scripted controller's settings and references to its primitive files."""
  _save(path, 'steer', goal_radius=float(goal_radius),
        primitives=primitive_references(path, primitive_paths), metadata=dict(metadata or {}))


def _build(path, state, module_class):
  try:
    module = module_class(networks.NetworkConfig.from_dict(state['network_config']))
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
    self._direction_command = metadata.get('command') == 'direction'
    self._stop_radius = float(metadata.get('stop_radius', 0.0))

  @torch.no_grad()
  def actions(self, observation):
    """Deterministic actions for an observation dict (batched or not)."""
    flat = torch.from_numpy(networks.flatten_observation(observation, self.obs_keys))
    return np.clip(self.policy(flat).numpy().astype(np.float64), -1.0, 1.0)

  def __call__(self, time_step):
    observation = time_step.observation
    if self._direction_command:
      command = np.asarray(observation['command'], np.float64)
      length = np.linalg.norm(command)
      if length <= self._stop_radius:
        return np.zeros(self.policy.config.action_dim)
      observation = dict(observation, command=command / length)
    return self.actions(observation)


def stack(policy_functions):
  """StackedPrimitives from `{task: PolicyFunction}` of one architecture, for batched use."""
  names = list(policy_functions)
  modules = [policy_functions[n].policy for n in names]
  configs = {(m.config.obs_keys, m.config.hidden, m.config.activation) for m in modules}
  if len(configs) != 1 or any(not isinstance(m, networks.GaussianPolicy) for m in modules):
    raise ValueError(f'Primitives must be Gaussian policies of one architecture, got {configs}.')
  with torch.no_grad():
    mean = np.stack([m.normalizer.mean.float().numpy() for m in modules])
    std = np.stack([torch.sqrt(m.normalizer.var.float() + 1e-8).numpy() for m in modules])
    linears = [list(m.mean.hidden) + [m.mean.out] for m in modules]
    layers = [(np.stack([ls[i].weight.numpy().T for ls in linears]),
               np.stack([ls[i].bias.numpy()[None] for ls in linears]))
              for i in range(len(linears[0]))]
  return primitives_lib.StackedPrimitives(names, modules[0].config.obs_keys, mean, std, layers,
                                          modules[0].config.activation, modules[0].normalizer.clip)


def primitive_paths(directory, tasks=primitives_lib.PRIMITIVE_TASKS):
  """`{task: DIRECTORY/TASK.pt}`; raises ValueError naming any that are missing."""
  paths = {task: os.path.join(directory, f'{task}.pt') for task in tasks}
  missing = [p for p in paths.values() if not os.path.isfile(p)]
  if missing:
    raise ValueError(f'Missing primitive policies {missing}: train them with '
                     'agents/run.py --task=TASK, or point --primitives at their folder.')
  return paths


def _load_references(path, references):
  folder = os.path.dirname(os.path.abspath(path))
  loaded = {}
  for reference in references:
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
          'retrain the selector with the current primitives.')
    loaded[reference['task']] = load_policy(primitive)
  return loaded


class SelectorFunction:
  """A trained selector: every `act_every` steps it picks a primitive (or nothing) and a scale."""

  def __init__(self, policy, primitives, act_every, metadata):
    self.policy = policy.eval()
    self.primitives = primitives  # StackedPrimitives.
    self.act_every = act_every
    self.metadata = metadata
    self._steps, self._action = 0, None

  @torch.no_grad()
  def select(self, observation):
    """The [choice, scale] selector action for one observation."""
    observation = primitives_lib.with_world_command(observation)
    flat = torch.from_numpy(networks.flatten_observation(observation, self.policy.config.obs_keys))
    return self.policy(flat).numpy().astype(np.float64)

  def __call__(self, time_step):
    if time_step.first() or self._action is None or self._steps % self.act_every == 0:
      self._action, self._steps = self.select(time_step.observation), 0
    self._steps += 1
    return primitives_lib.compose(self.primitives.actions(time_step.observation), self._action)


def load_policy(path):
  """Loads a policy file written by this module; returns `policy(time_step) -> action`."""
  state = checkpointing.load(path)
  if not isinstance(state, dict) or state.get('format') != FORMAT:
    raise checkpointing.CheckpointError(f'{path!r} is not a locogen policy file.')
  kind = state.get('kind')
  if state.get('version') != VERSION or kind not in KINDS:
    raise checkpointing.CheckpointError(
        f'{path!r} has version {state.get("version")!r} and kind {kind!r}; this locogen reads '
        f'version {VERSION} files of kinds {list(KINDS)}.')
  metadata = state.get('metadata', {})
  if kind == 'gaussian':
    return PolicyFunction(_build(path, state, networks.GaussianPolicy), metadata)
  primitives = _load_references(path, state.get('primitives', []))
  if kind == 'steer':
    return steer_lib.Steer(primitives, goal_radius=state['goal_radius'], metadata=metadata)
  return SelectorFunction(_build(path, state, networks.HybridPolicy), stack(primitives),
                          int(state['act_every']), metadata)
