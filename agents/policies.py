"""Policy files, and `load_policy`, which turns one into `policy(time_step) -> action`.

A policy file holds only tensors and plain values (format, version, kind, and the kind's
contents, with metadata such as the task it was trained on), so it loads with
`torch.load(weights_only=True)` and needs no other object from the training run. The returned
callable has exactly the signature `dm_control.viewer.launch(env, policy=...)` expects.

This module reads the 'gaussian' kind (one MLP policy: a primitive, a flat policy or a
command-conditioned general policy) itself; the methods that write other kinds register their
loaders (`agents/registry.py`). A file that references other policy files (a selector's
primitives) names each by its path relative to itself, with its SHA-256, so that a replaced
primitive is refused instead of silently driving a selector trained on another. References
stay inside the referencing file's folder: `references` copies primitives from elsewhere beside it.

Every field a loader reads is checked (`field`): a damaged or hand-edited file gives one
CheckpointError naming the field, never a KeyError at load or a ZeroDivisionError at step two.
A network is first built on torch's meta device, which allocates nothing: its size is checked
against `MAX_PARAMETERS` and each weight's shape against the file's before the real one is built.
"""

import hashlib
import math
import os

import numpy as np
import torch

from agents import checkpointing
from agents import files
from agents import networks
from agents import observations
from agents import registry

FORMAT = 'locogen-policy'
VERSION = 1
GAUSSIAN = 'gaussian'
_ACTIVATIONS = ('tanh', 'relu', 'elu')
# The largest network a policy file may hold, in values (weights, biases and the normaliser's
# statistics): 16 MB of float32, as many as one 2048x2048 layer. The pretrained networks hold
# 7k-22k, a 256x256 SAC policy 78k.
MAX_PARAMETERS = 1 << 22
MAX_HIDDEN_LAYERS = 16  # Each is a module even on the meta device; the pretrained have 2.
MAX_PRIMITIVES = 16  # References in one file, each loaded; the selector and steer have 4.
_REQUIRED = object()


def field(path, state, name, valid, expected, default=_REQUIRED, where=''):
  """`state[name]` if `valid(value)` holds; else a CheckpointError naming the field.

  `expected` says in words what the field must hold; `default` is returned when it is absent
  (without a default, absence is an error). `where` prefixes the name, e.g. 'metadata.'.
  """
  if not isinstance(state, dict):
    raise checkpointing.CheckpointError(
        f'{path!r}: {where.rstrip(".") or "the file"} must be a dict, got {type(state).__name__}.')
  if name not in state:
    if default is _REQUIRED:
      raise checkpointing.CheckpointError(f'{path!r} lacks {where}{name} ({expected}).')
    return default
  value = state[name]
  try:
    ok = bool(valid(value))
  except (TypeError, ValueError):
    ok = False
  if not ok:
    raise checkpointing.CheckpointError(
        f'{path!r} has an invalid {where}{name}: {repr(value)[:80]} (expected {expected}).')
  return value


def is_number(value):
  """A finite int or float (not a bool)."""
  return (isinstance(value, (int, float)) and not isinstance(value, bool) and
          math.isfinite(value))


def is_count(value):
  """An int of at least 1 (not a bool)."""
  return isinstance(value, int) and not isinstance(value, bool) and value >= 1


def is_dict(value):
  return isinstance(value, dict)


def save(path, kind, **contents):
  """Writes a policy file of `kind` atomically."""
  checkpointing.save(dict(format=FORMAT, version=VERSION, kind=kind, **contents), path)


def save_network_policy(path, kind, policy, metadata=None, stop_at_goal=None):
  """Writes a policy module built from a NetworkConfig (its config and weights) atomically.

  `stop_at_goal`, a radius, records that the policy walks along a unit heading command and is
  run on goto through `StopAtGoal` with that radius.
  """
  metadata = dict(metadata or {})
  if stop_at_goal is not None:
    metadata.update(command='direction', stop_radius=float(stop_at_goal))
  save(path, kind, network_config=policy.config.to_dict(), state_dict=policy.state_dict(),
       metadata=metadata)


def save_policy(path, policy, metadata=None, stop_at_goal=None):
  """Writes a GaussianPolicy (see `save_network_policy`)."""
  save_network_policy(path, GAUSSIAN, policy, metadata, stop_at_goal)


def save_fixed_heading(path, policy, heading, metadata=None):
  """Writes a GaussianPolicy that walks along a unit heading command as a primitive: it is run
  through `FixedHeading`, always commanded along the world `heading` (radians)."""
  save_policy(path, policy, dict(metadata or {}, command='fixed_heading', heading=float(heading)))


def sha256(path):
  with open(path, 'rb') as f:
    return hashlib.sha256(f.read()).hexdigest()


def _folder(path):
  return os.path.realpath(os.path.dirname(os.path.abspath(path)))


def _inside(folder, path):
  return os.path.commonpath([folder, path]) == folder


def references(path, policy_paths):
  """[{task, path relative to the file at `path`, sha256}] for `{task: policy path}`.

  A policy outside the folder of `path` is copied into it first, as TASK.pt (a run folder then
  holds its selector and the primitives it selects among), since references may not leave it.
  """
  folder = _folder(path)
  referenced = []
  for task, source in policy_paths.items():
    with open(source, 'rb') as f:
      data = f.read()
    digest = hashlib.sha256(data).hexdigest()
    target = os.path.realpath(source)
    if not _inside(folder, target):
      target = os.path.join(folder, f'{task}.pt')
      if not os.path.exists(target):
        files.write_bytes(target, data)
      elif sha256(target) != digest:
        raise ValueError(f'Cannot copy primitive {source!r} beside {path!r}: a different '
                         f'{task}.pt is there already.')
    referenced.append({'task': task, 'path': os.path.relpath(target, folder), 'sha256': digest})
  return referenced


def _reference_file(path, folder, index, relative):
  """The primitive file reference `index` names, inside `folder`, or a CheckpointError."""
  candidate = os.path.realpath(os.path.join(folder, relative))
  if not (_inside(folder, candidate) and os.path.isfile(candidate)):
    # Files copied elsewhere keep their primitives beside them.
    beside = os.path.realpath(os.path.join(folder, os.path.basename(relative)))
    if _inside(folder, beside) and os.path.isfile(beside):
      return beside
    where = 'inside its folder' if _inside(folder, candidate) else 'outside its folder, refused'
    raise checkpointing.CheckpointError(
        f'{path!r} needs primitive {relative!r} (primitives[{index}]: {where}), which is not '
        f'there nor beside it; copy the primitive into {folder}.')
  return candidate


def load_references(path, referenced):
  """`{task: PolicyFunction or FixedHeading}` for the `references` stored in the file at `path`.

  Each must lie in the folder of `path` (its real path, links resolved) and match its SHA-256;
  it is hashed and loaded from the same bytes, read once. Each must be a primitive: a plain
  network policy or one behind `FixedHeading`, not a selector, a steer file or a policy behind
  `StopAtGoal`.
  """
  if not isinstance(referenced, list) or not 1 <= len(referenced) <= MAX_PRIMITIVES:
    raise checkpointing.CheckpointError(
        f'{path!r} has an invalid primitives: {repr(referenced)[:80]} (expected a non-empty list '
        f'of at most {MAX_PRIMITIVES} references: MAX_PRIMITIVES in agents/policies.py).')
  folder = _folder(path)
  loaded = {}
  for index, reference in enumerate(referenced):
    where = f'primitives[{index}].'
    task = field(path, reference, 'task', lambda v: isinstance(v, str) and v not in loaded,
                 'a task name, once', where=where)
    relative = field(path, reference, 'path', lambda v: isinstance(v, str) and v,
                     'a path relative to the file', where=where)
    digest = field(path, reference, 'sha256', lambda v: isinstance(v, str) and len(v) == 64,
                   'a SHA-256 in hex', where=where)
    primitive = _reference_file(path, folder, index, relative)
    data = checkpointing.read(primitive)
    if hashlib.sha256(data).hexdigest() != digest:
      raise checkpointing.CheckpointError(
          f'{primitive!r} is not the primitive {path!r} was made with (its SHA-256 differs); '
          'retrain it with the current primitives.')
    policy = _from_state(primitive, checkpointing.decode(data, primitive))
    if type(policy) not in (PolicyFunction, FixedHeading):  # pylint: disable=unidiomatic-typecheck
      raise checkpointing.CheckpointError(
          f'{path!r}: primitives[{index}] ({primitive!r}) is a {type(policy).__name__}, not a '
          'primitive (a plain network policy, or one of a fixed heading).')
    loaded[task] = policy
  return loaded


def primitive_paths(directory, tasks):
  """`{task: DIRECTORY/TASK.pt}`; raises ValueError naming any that are missing."""
  paths = {task: os.path.join(directory, f'{task}.pt') for task in tasks}
  missing = [p for p in paths.values() if not os.path.isfile(p)]
  if missing:
    raise ValueError(f'Missing primitive policies {missing}: train them with '
                     'agents/run.py --task=TASK, or point --primitives at their folder.')
  return paths


def network_config(path, state):
  """The NetworkConfig in the file's `network_config`, each field checked."""
  values = field(path, state, 'network_config', is_dict, 'a dict of the network\'s settings')
  where = 'network_config.'
  check = lambda name, valid, expected, **kw: field(path, values, name, valid, expected,
                                                    where=where, **kw)
  check('obs_keys', lambda v: isinstance(v, (list, tuple)) and v and
        all(isinstance(k, str) for k in v), 'a list of observation names')
  check('obs_dim', is_count, 'a positive int')
  check('action_dim', is_count, 'a positive int')
  check('hidden', lambda v: isinstance(v, (list, tuple)) and len(v) <= MAX_HIDDEN_LAYERS and
        all(map(is_count, v)), f'a list of at most {MAX_HIDDEN_LAYERS} positive layer sizes '
        '(MAX_HIDDEN_LAYERS in agents/policies.py)')
  check('activation', lambda v: v in _ACTIVATIONS, f'one of {list(_ACTIVATIONS)}')
  for name in ('noise_obs', 'noise_hidden'):
    check(name, lambda v: is_number(v) and v >= 0, 'a finite std >= 0', default=0.0)
  check('init_log_std', is_number, 'a finite number', default=-0.5)
  try:
    return networks.NetworkConfig.from_dict(values)
  except TypeError as e:
    raise checkpointing.CheckpointError(f'{path!r} has an invalid network_config: {e}.') from e


def _mismatch(path, error):
  reason = (str(error).strip().splitlines() or [''])[0][:200]
  return checkpointing.CheckpointError(
      f'{path!r}: its state_dict does not match its network_config ({reason}).')


def _check_shapes(path, config, weights, module_class, kwargs):
  """Refuses a network past MAX_PARAMETERS, or weights of other shapes, before building it."""
  try:
    with torch.device('meta'):  # Shapes only: the sizes the file declares allocate nothing.
      shapes = {key: tuple(value.shape)
                for key, value in module_class(config, **kwargs).state_dict().items()}
  except (KeyError, TypeError, ValueError, RuntimeError) as e:
    raise _mismatch(path, e) from e
  size = sum(math.prod(shape) for shape in shapes.values())
  if size > MAX_PARAMETERS:
    raise checkpointing.CheckpointError(
        f'{path!r}: network_config.hidden {list(config.hidden)} (with obs_dim {config.obs_dim}) '
        f'makes a network of {size:,} parameters, past the limit of {MAX_PARAMETERS:,} '
        '(MAX_PARAMETERS in agents/policies.py).')
  for key in list(shapes) + [key for key in weights if key not in shapes]:
    value = weights.get(key)
    if key not in shapes:
      problem = 'is not in the network its network_config makes'
    elif not isinstance(value, torch.Tensor):
      found = 'absent' if value is None else f'a {type(value).__name__}'
      problem = f'is {found}, not a tensor of shape {shapes[key]}'
    elif value.shape != shapes[key]:
      problem = (f'is shape {tuple(value.shape)}, but its network_config makes it shape '
                 f'{shapes[key]}')
    else:
      continue
    raise checkpointing.CheckpointError(f'{path!r}: state_dict[{key!r}] {problem}.')


def build(path, state, module_class, **kwargs):
  """`module_class(config, **kwargs)` with the file's network config and weights, in eval mode."""
  config = network_config(path, state)
  weights = field(path, state, 'state_dict', is_dict, 'a dict of tensors')
  _check_shapes(path, config, weights, module_class, kwargs)
  try:
    module = module_class(config, **kwargs)
    module.load_state_dict(weights)
  except (KeyError, TypeError, ValueError, RuntimeError) as e:
    raise _mismatch(path, e) from e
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


class GoalVelocity:
  """Runs a policy that follows a velocity command (the joystick task's) on goto.

  Its command is the velocity towards the goal, as a share of the top speed: full speed farther
  than `slow_distance` from the goal, slowing in proportion nearer, and zero within `radius`.
  The policy itself stops and stands there: a zero command is one it was trained on.
  """

  def __init__(self, policy, radius, slow_distance):
    self.policy = policy
    self.radius = float(radius)
    self.slow_distance = float(slow_distance)
    self.metadata = policy.metadata

  @property
  def label(self):
    return f'velocity to goal (stop within {self.radius:g} m, slow within {self.slow_distance:g} m)'

  def __call__(self, time_step):
    observation = time_step.observation
    command = np.asarray(observation['command'], np.float64)
    distance = np.linalg.norm(command, axis=-1, keepdims=True)
    share = np.where(distance <= self.radius, 0.0,
                     np.minimum(1.0, distance / self.slow_distance) / np.maximum(distance, 1e-9))
    return self.policy.actions(dict(observation, command=command * share))


class FixedHeading:
  """Runs a policy that walks along a unit heading command as a primitive of one world heading.

  Its command is always `heading`'s unit vector in the torso's yaw frame, whatever the task's
  command says, so it walks along that heading inside any task, as a primitive does.
  """

  def __init__(self, policy, heading):
    self.policy = policy
    self.heading = float(heading)
    self.metadata = policy.metadata
    self._direction = np.array([math.cos(self.heading), math.sin(self.heading)])

  @property
  def label(self):
    return f'fixed heading ({math.degrees(self.heading):g} degrees)'

  def observation(self, observation):
    """`observation` with this primitive's command (batched or not)."""
    return observations.with_heading_command(observation, self._direction)

  def actions(self, observation):
    return self.policy.actions(self.observation(observation))

  def __call__(self, time_step):
    return self.actions(time_step.observation)


def without_fixed_heading(policy):
  """The policy a FixedHeading runs (the policy itself if it is none)."""
  return policy.policy if isinstance(policy, FixedHeading) else policy


PREVIOUS_ACTION = 'previous_action'


class PreviousAction:
  """Feeds a policy its own previous action (zeros when an episode starts) as the input
  'previous_action'.

  A network distilled from a planner needs it: the planner's action depends on the plan it is in
  the middle of (the phase of its gait), which the observation alone does not show.
  """

  label = 'previous action fed back'

  def __init__(self, policy, action_size):
    self.policy = policy
    self.metadata = policy.metadata
    self._previous = np.zeros(action_size)

  def __call__(self, time_step):
    if time_step.first():
      self._previous = np.zeros_like(self._previous)
    observation = dict(time_step.observation, **{PREVIOUS_ACTION: self._previous})
    action = self.policy(time_step._replace(observation=observation))
    self._previous = np.array(action, np.float64)
    return action


def wrappers(policy):
  """The labels of the wrappers around a loaded policy, outermost first (for reports)."""
  labels = []
  while isinstance(policy, (StopAtGoal, GoalVelocity, PreviousAction, FixedHeading)):
    labels.append(policy.label)
    policy = policy.policy
  return labels


def load_network_policy(path, state, module_class):
  """The policy of a file written by `save_network_policy`, through the wrapper it records."""
  metadata = field(path, state, 'metadata', is_dict, 'a dict', default={})
  policy = PolicyFunction(build(path, state, module_class), metadata)
  command = field(path, metadata, 'command',
                  lambda v: v in ('direction', 'goal_velocity', 'fixed_heading'),
                  "'direction', 'goal_velocity', 'fixed_heading' or absent", default=None,
                  where='metadata.')
  wrapped = policy
  if command == 'fixed_heading':
    if 'command' not in policy.obs_keys:
      raise checkpointing.CheckpointError(
          f"{path!r}: metadata.command 'fixed_heading' needs a network that reads the command.")
    heading = field(path, metadata, 'heading', is_number, 'a finite heading (radians)',
                    where='metadata.')
    wrapped = FixedHeading(policy, heading)
  elif command is not None:
    radius = field(path, metadata, 'stop_radius', lambda v: is_number(v) and v >= 0,
                   'a finite radius >= 0 (m)', where='metadata.')
  if command == 'direction':
    wrapped = StopAtGoal(policy, radius)
  elif command == 'goal_velocity':
    slow = field(path, metadata, 'slow_distance', lambda v: is_number(v) and v > 0,
                 'a finite distance > 0 (m)', where='metadata.')
    wrapped = GoalVelocity(policy, radius, slow)
  if PREVIOUS_ACTION in policy.obs_keys:
    wrapped = PreviousAction(wrapped, policy.action_size)
  return wrapped


def _load_gaussian(path, state):
  return load_network_policy(path, state, networks.GaussianPolicy)


def load_policy(path):
  """Loads a policy file; returns `policy(time_step) -> action`."""
  return _from_state(path, checkpointing.load(path))


def resolve(name_or_path):
  """The policy file that `name_or_path` means: a file there, else a pretrained controller.

  A pretrained controller is named by its file in the installed agents/pretrained folder, with or
  without '.pt' ('walk_flat', 'walk_flat.pt'), so the name works from any folder. A file at the
  path wins over a name.

  Raises:
    CheckpointError: If it is neither; the message lists the pretrained names.
  """
  path = os.fspath(name_or_path)
  if os.path.isfile(path):
    return path
  folder = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'pretrained')
  names = sorted(entry[:-len('.pt')] for entry in os.listdir(folder) if entry.endswith('.pt'))
  name = path[:-len('.pt')] if path.endswith('.pt') else path
  if name in names:  # A bare name only: 'runs/walk_flat' is a path that is missing.
    return os.path.join(folder, f'{name}.pt')
  raise checkpointing.CheckpointError(
      f'No checkpoint at {path!r}, and no pretrained controller has that name; the pretrained '
      f'ones are {", ".join(names)}.')


def _from_state(path, state):
  if not isinstance(state, dict) or state.get('format') != FORMAT:
    raise checkpointing.CheckpointError(f'{path!r} is not a locogen policy file.')
  kind = state.get('kind')
  load = (_load_gaussian if kind == GAUSSIAN else
          registry.policy_loader(kind) if isinstance(kind, str) else None)
  if state.get('version') != VERSION or load is None:
    raise checkpointing.CheckpointError(
        f'{path!r} has version {state.get("version")!r} and kind {kind!r}; this locogen reads '
        f'version {VERSION} files of kinds {[GAUSSIAN, *registry.policy_kinds()]}.')
  return load(path, state)
