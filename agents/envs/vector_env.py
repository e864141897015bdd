"""Several dm_env environments stepped together, spread over worker processes.

`BatchedEnvironment` looks like one dm_env environment whose timesteps carry a leading batch axis:
`step_type`, `reward` and `discount` are arrays, and each observation entry is stacked. A FIRST
timestep's reward and discount, None in dm_env, read 0 and 1. As in dm_env, the step after an
environment's LAST timestep resets that environment and ignores its action.

A batch is built from worker groups, each stepping a contiguous slice of the environments:
`LocalGroup` (in this process), `ProcessGroup` (a worker process), and elsewhere Ray actors
(`ray_env`) and one MuJoCo batch (`rollout_env`). `batched(make_environment, num_envs,
num_workers)` makes one of worker processes, or with `num_workers=0` one in this process (for
tests and debugging); two workers keep two cores busy. `stack_time_steps` turns a list of
time steps into one batched time step.

Failures leave the batch in a known state. Actions are checked (shape, finite, real) before any
environment sees them. Every worker's reply is read before an error is raised, so no stale reply
is left in a pipe. A step that fails partway (some environments stepped, others not) marks the
batch: the next `step` raises until `reset()`. A dead worker raises WorkerError naming it and its
exit code or signal.
"""

import multiprocessing as mp
import pickle
import signal
import traceback

import dm_env
import numpy as np


def stack_time_steps(timesteps):
  """One time step whose fields are those of `timesteps` stacked along a leading axis (a
  FIRST step's reward and discount, None in dm_env, read 0 and 1)."""
  step_type = np.array([t.step_type for t in timesteps], dtype=np.int8)
  reward = np.array([0.0 if t.reward is None else t.reward for t in timesteps])
  discount = np.array([1.0 if t.discount is None else t.discount for t in timesteps])
  observation = {k: np.stack([t.observation[k] for t in timesteps])
                 for k in timesteps[0].observation}
  return dm_env.TimeStep(step_type, reward, discount, observation)


def concat_time_steps(parts):
  """One batched time step of batched `parts`, concatenated in order."""
  return dm_env.TimeStep(
      np.concatenate([p.step_type for p in parts]), np.concatenate([p.reward for p in parts]),
      np.concatenate([p.discount for p in parts]),
      {k: np.concatenate([p.observation[k] for p in parts]) for k in parts[0].observation})


def reraise(error, trace, where):
  """Raises `error`, which a worker sent with its traceback `trace`, naming `where` it ran."""
  message = f'{error} (in {where}:\n{trace})'
  try:  # The same type, so callers can catch what the environment raised.
    raised = type(error)(message)
  except Exception:  # pylint: disable=broad-except
    raised = RuntimeError(message)
  raise raised from error


class LocalGroup:
  """A slice of environments stepped in this process."""

  in_process = True  # A batch calls it directly; it is then the batch's only group.

  def __init__(self, make_environment, indices, info=None):
    self.envs = [make_environment(i) for i in indices]
    self._info = info

  @property
  def num_envs(self):
    return len(self.envs)

  def _with_info(self, timesteps):
    if self._info is None:
      return stack_time_steps(timesteps), {}
    infos = [self._info(env) for env in self.envs]
    return stack_time_steps(timesteps), {k: np.array([i[k] for i in infos]) for k in infos[0]}

  def reset(self):
    return self._with_info([env.reset() for env in self.envs])

  def step(self, actions):
    return self._with_info([env.step(a) for env, a in zip(self.envs, actions)])

  def call(self, function, arguments=None):
    if arguments is None:
      return [function(env) for env in self.envs]
    return [function(env, argument) for env, argument in zip(self.envs, arguments)]

  def close(self):
    for env in self.envs:
      env.close()


class WorkerError(RuntimeError):
  """An environment worker process died, or cannot be reached."""


def random_state(environment):
  """The state of the environment's numpy RandomState (its task's `random`), or None."""
  random = getattr(getattr(environment, 'task', None), 'random', None)
  return random.get_state() if isinstance(random, np.random.RandomState) else None


def set_random_state(environment, state):
  """Sets what `random_state` returned, so the environment continues that stream."""
  random = getattr(getattr(environment, 'task', None), 'random', None)
  if state is not None and isinstance(random, np.random.RandomState):
    random.set_state(state)


def _reply(connection, ok, result):
  try:
    connection.send((ok, result))
  except (pickle.PicklingError, TypeError, AttributeError):  # An error that does not pickle.
    error, trace = result
    connection.send((False, (RuntimeError(f'{type(error).__name__}: {error}'), trace)))


def _worker(connection, make_environment, indices, info):
  # The parent handles Ctrl-C: it saves its checkpoint, then closes the workers.
  signal.signal(signal.SIGINT, signal.SIG_IGN)
  group = failure = None
  try:
    try:
      group = LocalGroup(make_environment, indices, info)
    except Exception as error:  # pylint: disable=broad-except
      failure = (error, traceback.format_exc())  # Reported as the reply to the first command.
    while True:
      command, argument = connection.recv()
      if command == 'close':
        break
      if group is None:
        _reply(connection, False, failure)
        continue
      try:
        result = getattr(group, command)(*argument)
      except Exception as error:  # pylint: disable=broad-except
        # Sent back and raised in the parent, where the caller can see and handle it.
        _reply(connection, False, (error, traceback.format_exc()))
      else:
        _reply(connection, True, result)
  except (KeyboardInterrupt, EOFError, OSError):
    pass  # The parent is gone, or closed the pipe: nothing to report to, so exit quietly.
  finally:
    try:
      if group is not None:
        group.close()
      connection.close()
    except Exception:  # pylint: disable=broad-except
      pass


class ProcessGroup:
  """A slice of environments owned by a worker process."""

  in_process = False

  def __init__(self, context, make_environment, indices, info, number):
    self._number, self._indices = number, list(indices)
    self.num_envs = len(self._indices)
    self._connection, child = context.Pipe()
    self._process = context.Process(target=_worker,
                                    args=(child, make_environment, indices, info), daemon=True)
    self._process.start()
    child.close()

  def _dead(self):
    """The WorkerError for a worker whose pipe is broken, with its exit code or signal."""
    self._process.join(timeout=2)
    code = self._process.exitcode
    if code is None:
      status = 'closed its pipe but is still running'
    elif code < 0:
      try:
        status = f'was killed by signal {signal.Signals(-code).name}'
      except ValueError:
        status = f'was killed by signal {-code}'
    else:
      status = f'exited with code {code}'
    return WorkerError(
        f'Environment worker {self._number} (pid {self._process.pid}, environments '
        f'{self._indices[0]}-{self._indices[-1]}) {status}; its environments are lost.')

  def send(self, command, *argument):
    try:
      self._connection.send((command, argument))
    except OSError:  # BrokenPipeError, ConnectionResetError: the worker is gone.
      raise self._dead() from None

  def discard_reply(self, timeout=10.0):
    """Reads and drops one reply; False if none came, so the pipe can no longer be trusted."""
    try:
      if not self._connection.poll(timeout):
        return False
      self._connection.recv()
      return True
    except Exception:  # pylint: disable=broad-except
      return False

  def receive(self):
    try:
      ok, result = self._connection.recv()
    except (EOFError, OSError):
      raise self._dead() from None
    if not ok:
      error, trace = result
      reraise(error, trace, 'an environment worker')
    return result

  def close(self):
    try:
      self._connection.send(('close', ()))
    except OSError:
      pass
    self._process.join(timeout=5)
    if self._process.is_alive():
      self._process.kill()
      self._process.join(timeout=5)
    self._connection.close()


class BatchedEnvironment:
  """One batch over worker groups, each stepping its contiguous slice of the environments.

  A group has `num_envs` and `in_process`, and runs the commands 'reset', 'step' (its slice of
  the actions) and 'call'. A group in this process (`in_process`) is called directly and is the
  batch's only one; the others (worker processes, Ray actors) take `send(command, *arguments)`,
  `receive()` and `discard_reply()`, and run concurrently.
  """

  def __init__(self, groups, observation_spec, action_spec):
    """A batch of `groups`, whose environments have these specs."""
    groups = list(groups)
    if not groups:
      raise ValueError('A batch needs at least one group of environments.')
    if len(groups) > 1 and any(group.in_process for group in groups):
      raise ValueError('A group in this process steps alone: one group per batch.')
    self._groups = groups
    self._splits = [group.num_envs for group in groups]
    self._offsets = np.cumsum([0] + self._splits)
    self.num_envs = int(self._offsets[-1])
    self._observation_spec, self._action_spec = observation_spec, action_spec
    self._local = groups[0].in_process
    self._broken = None  # Why the batch needs a reset, after a step that failed partway.
    self._out_of_step = False  # A reply may be left unread in a pipe: nothing can be trusted.
    self.info = {}

  def _run(self, command, *arguments):
    """Runs `command` on every group (remote ones concurrently); returns their results.

    Every reply is read before the first error is raised, so none is left for a later call.
    """
    if self._local:
      return [getattr(self._groups[0], command)(*(a[0] for a in arguments))]
    if self._out_of_step:
      raise WorkerError('The environment workers\' replies are out of step after an interrupted '
                        'read; close this batch and build a new one.')
    errors, waiting = [], []
    for i, group in enumerate(self._groups):
      try:
        group.send(command, *(a[i] for a in arguments))
        waiting.append(group)
      except WorkerError as error:
        errors.append(error)
    results = []
    try:
      while waiting:
        try:
          results.append(waiting[0].receive())
        except Exception as error:  # pylint: disable=broad-except
          errors.append(error)
        waiting.pop(0)
    except BaseException:
      # Interrupted (Ctrl-C, SIGTERM) while waiting. The workers reply all the same: read those
      # replies now, or the next command would get them instead of its own.
      self._out_of_step = not all([group.discard_reply() for group in waiting])
      raise
    if errors:
      raise errors[0]
    return results

  def _split(self, values):
    return [values[a:b] for a, b in zip(self._offsets[:-1], self._offsets[1:])]

  def _gather(self, results):
    timesteps, infos = zip(*results)
    self.info = {k: np.concatenate([i[k] for i in infos]) for k in infos[0]}
    return concat_time_steps(timesteps)

  def _mark_broken(self, error):
    self._broken = f'{type(error).__name__}: {(str(error).splitlines() or [""])[0][:200]}'

  def reset(self):
    try:
      timestep = self._gather(self._run('reset'))
    except BaseException as error:
      self._mark_broken(error)
      raise
    self._broken = None
    return timestep

  def _check(self, actions):
    """`actions` as float64, or ValueError: before any environment steps, none steps."""
    actions = np.asarray(actions)
    if actions.dtype.kind not in 'biuf':  # Complex, strings, objects: never cut to a float.
      raise ValueError(f'Actions must be real numbers, got dtype {actions.dtype}.')
    expected = (self.num_envs,) + self._action_spec.shape
    if actions.shape != expected:
      raise ValueError(f'Expected actions of shape {expected}, got {actions.shape}.')
    actions = actions.astype(np.float64)
    finite = np.isfinite(actions.reshape(self.num_envs, -1)).all(-1)
    if not finite.all():
      raise ValueError(f'Actions of environments {np.flatnonzero(~finite).tolist()} contain NaN '
                       'or inf; no environment was stepped.')
    return actions

  def step(self, actions):
    if self._broken is not None:
      raise RuntimeError(f'A step failed partway ({self._broken}), so some environments moved '
                         'and others did not: call reset() first.')
    actions = self._check(actions)
    try:
      return self._step(actions)
    except BaseException as error:
      self._mark_broken(error)
      raise

  def _step(self, actions):
    """Steps every group with its slice of the checked `actions`; returns the whole batch."""
    return self._gather(self._run('step', self._split(actions)))

  def call(self, function, arguments=None):
    """`[function(env) for env in envs]`, or `function(env, argument)` with one argument per
    environment; `function` (and the arguments) must be picklable."""
    if arguments is not None and len(arguments) != self.num_envs:
      raise ValueError(f'Expected {self.num_envs} arguments, got {len(arguments)}.')
    parts = [None] * len(self._groups) if arguments is None else self._split(list(arguments))
    results = self._run('call', [function] * len(self._groups), parts)
    return [r for part in results for r in part]

  def random_states(self):
    """Every environment's `random_state`, to be checkpointed."""
    return self.call(random_state)

  def set_random_states(self, states):
    """Continues each environment's random stream from `random_states()`."""
    self.call(set_random_state, states)

  def observation_spec(self):
    return self._observation_spec

  def action_spec(self):
    return self._action_spec

  def close(self):
    for group in self._groups:
      group.close()

  def __enter__(self):
    return self

  def __exit__(self, *unused):
    self.close()


def batched(make_environment, num_envs, num_workers=0, info=None):
  """`num_envs` environments made by `make_environment(index)`, on `num_workers` processes.

  Args:
    make_environment: Picklable callable, index -> dm_env environment.
    num_envs: Number of environments.
    num_workers: Worker processes, each owning a contiguous slice; 0 steps everything in this
      process.
    info: Optional picklable callable, env -> dict of floats, evaluated after every step (for
      example the speed along the command); the latest values are in the batch's `info`.

  Returns:
    A BatchedEnvironment.
  """
  if num_envs < 1:
    raise ValueError(f'num_envs must be at least 1, got {num_envs}.')
  if num_workers < 0:
    raise ValueError(f'num_workers must be >= 0, got {num_workers}.')
  probe = make_environment(0)
  specs = probe.observation_spec(), probe.action_spec()
  probe.close()
  if num_workers == 0:
    return BatchedEnvironment([LocalGroup(make_environment, range(num_envs), info)], *specs)
  # spawn, not fork: the parent may hold torch threads and OpenGL contexts.
  context = mp.get_context('spawn')
  slices = np.array_split(np.arange(num_envs), min(num_workers, num_envs))
  groups = []
  try:
    for number, indices in enumerate(slices):
      groups.append(ProcessGroup(context, make_environment, list(indices), info, number))
  except BaseException:
    for group in groups:
      group.close()
    raise
  return BatchedEnvironment(groups, *specs)
