"""The policy-file format: writing policy files, and `load_policy`, which turns one into
`policy(time_step) -> action`.

A policy file holds only tensors and plain values (format, version, kind, and the kind's
contents, with metadata such as the task it was trained on), so it loads with
`torch.load(weights_only=True)` and needs no other object from the training run. The returned
callable has exactly the signature `dm_control.viewer.launch(env, policy=...)` expects.

This module reads the 'gaussian' kind (one MLP policy: a primitive, a flat policy or a
command-conditioned general policy) itself; every other kind is registered where it is defined
(`kinds`), so that loading a file imports no learning method. A file that references other policy
files (a selector's primitives) names each by its path relative to itself, with its SHA-256, so
that a replaced primitive is refused instead of silently driving a selector trained on another.
References stay inside the referencing file's folder: `references` copies primitives from
elsewhere beside it.

Every field a loader reads is checked (`fields.field`), and a network is rebuilt only after its
size and shapes are (`building`).
"""


import hashlib
import os

from agents import networks
from agents.policies import building
from agents.policies import kinds
from agents.policies import pretrained
from agents.policies.fields import field, is_dict, is_number
from agents.policies.wrappers import (FixedHeading, GoalVelocity, PolicyFunction, PREVIOUS_ACTION,
                                      PreviousAction, StopAtGoal, wrappers)
from agents.utils import checkpointing
from agents.utils import files
import locogen_suite

FORMAT = 'locogen-policy'
VERSION = 1
GAUSSIAN = 'gaussian'
MAX_PRIMITIVES = 16  # References in one file, each loaded; the selector and steer have 4.
SLOW_DISTANCE = 2.0  # Metres: a goal-velocity controller's full speed beyond (goto's carrot rows).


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


def save_goal_velocity(source, path, slow_distance=SLOW_DISTANCE,
                       radius=locogen_suite.GOAL_RADIUS):
  """Writes the velocity-command policy file `source` (a joystick run's) to `path` as a goto
  controller: the network unchanged, run through `GoalVelocity`, commanded towards the goal at
  full speed, slower within `slow_distance` metres, and with a zero command within `radius`.

  Raises:
    CheckpointError: If `source` is not a plain policy file of a velocity-command task.
    ValueError: If `slow_distance` or `radius` is not a positive number.
  """
  for name, value in (('slow_distance', slow_distance), ('radius', radius)):
    if not is_number(value) or value <= 0:
      raise ValueError(f'{name} must be a positive number of metres, got {value!r}.')
  source = pretrained.resolve(source)
  policy = load_policy(source)  # Every field checked, as for any policy file.
  if not isinstance(policy, PolicyFunction):
    raise checkpointing.CheckpointError(
        f'{source!r} already runs through {wrappers(policy)}; give the plain policy '
        f'file of a joystick run.')
  task = policy.metadata.get('task')
  if 'command' not in policy.obs_keys or task != 'joystick':
    raise checkpointing.CheckpointError(
        f'{source!r} was trained on {task!r}; a goto controller by velocity needs a policy of '
        f'the joystick task, which reads a velocity command.')
  state = checkpointing.load(source)
  metadata = dict(state['metadata'], command='goal_velocity', stop_radius=float(radius),
                  slow_distance=float(slow_distance))
  save(path, state['kind'], network_config=state['network_config'],
       state_dict=state['state_dict'], metadata=metadata)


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
        f'of at most {MAX_PRIMITIVES} references: MAX_PRIMITIVES in '
        'agents/policies/file_format.py).')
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


def load_network_policy(path, state, module_class):
  """The policy of a file written by `save_network_policy`, through the wrapper it records."""
  metadata = field(path, state, 'metadata', is_dict, 'a dict', default={})
  policy = PolicyFunction(building.build(path, state, module_class), metadata)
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


kinds.register(GAUSSIAN, _load_gaussian)


def load_policy(path):
  """Loads a policy file; returns `policy(time_step) -> action`."""
  return _from_state(path, checkpointing.load(path))


def _from_state(path, state):
  if not isinstance(state, dict) or state.get('format') != FORMAT:
    raise checkpointing.CheckpointError(f'{path!r} is not a locogen policy file.')
  kind = state.get('kind')
  load = kinds.loader(kind) if isinstance(kind, str) else None
  if state.get('version') != VERSION or load is None:
    raise checkpointing.CheckpointError(
        f'{path!r} has version {state.get("version")!r} and kind {kind!r}; this locogen reads '
        f'version {VERSION} files of kinds {list(kinds.names())}.')
  return load(path, state)
