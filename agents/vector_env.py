"""Several dm_env environments stepped together, spread over worker processes.

`BatchedEnvironment` looks like one dm_env environment whose timesteps carry a leading batch axis:
`step_type`, `reward` and `discount` are arrays, and each observation entry is stacked. A FIRST
timestep's reward and discount, None in dm_env, read 0 and 1. As in dm_env, the step after an
environment's LAST timestep resets that environment and ignores its action.

With `num_workers=0` the environments live in this process (for tests and debugging); otherwise
each worker process owns a contiguous slice of them and steps it while the others do too, so two
workers keep two cores busy.
"""

import multiprocessing as mp
import traceback

import dm_env
import numpy as np


def _stack(timesteps):
  step_type = np.array([t.step_type for t in timesteps], dtype=np.int8)
  reward = np.array([0.0 if t.reward is None else t.reward for t in timesteps])
  discount = np.array([1.0 if t.discount is None else t.discount for t in timesteps])
  observation = {k: np.stack([t.observation[k] for t in timesteps])
                 for k in timesteps[0].observation}
  return dm_env.TimeStep(step_type, reward, discount, observation)


def _concat(parts):
  return dm_env.TimeStep(
      np.concatenate([p.step_type for p in parts]), np.concatenate([p.reward for p in parts]),
      np.concatenate([p.discount for p in parts]),
      {k: np.concatenate([p.observation[k] for p in parts]) for k in parts[0].observation})


class _LocalGroup:
  """A slice of environments stepped in this process."""

  def __init__(self, make_environment, indices, info=None):
    self.envs = [make_environment(i) for i in indices]
    self._info = info

  def _with_info(self, timesteps):
    if self._info is None:
      return _stack(timesteps), {}
    infos = [self._info(env) for env in self.envs]
    return _stack(timesteps), {k: np.array([i[k] for i in infos]) for k in infos[0]}

  def reset(self):
    return self._with_info([env.reset() for env in self.envs])

  def step(self, actions):
    return self._with_info([env.step(a) for env, a in zip(self.envs, actions)])

  def call(self, function):
    return [function(env) for env in self.envs]

  def close(self):
    for env in self.envs:
      env.close()


def _worker(connection, make_environment, indices, info):
  group = _LocalGroup(make_environment, indices, info)
  try:
    while True:
      command, argument = connection.recv()
      if command == 'close':
        break
      try:
        connection.send((True, getattr(group, command)(*argument)))
      except Exception as error:  # pylint: disable=broad-except
        # Sent back and raised in the parent, where the caller can see and handle it.
        connection.send((False, (error, traceback.format_exc())))
  except (KeyboardInterrupt, EOFError):
    pass
  finally:
    group.close()
    connection.close()


class _RemoteGroup:
  """A slice of environments owned by a worker process."""

  def __init__(self, context, make_environment, indices, info):
    self._connection, child = context.Pipe()
    self._process = context.Process(target=_worker,
                                    args=(child, make_environment, indices, info), daemon=True)
    self._process.start()
    child.close()

  def send(self, command, *argument):
    self._connection.send((command, argument))

  def receive(self):
    try:
      ok, result = self._connection.recv()
    except EOFError:
      raise RuntimeError('An environment worker process died; see its traceback above.') from None
    if not ok:
      error, trace = result
      message = f'{error} (in an environment worker:\n{trace})'
      try:  # The same type, so callers can catch what the environment raised.
        raised = type(error)(message)
      except Exception:  # pylint: disable=broad-except
        raised = RuntimeError(message)
      raise raised from error
    return result

  def close(self):
    try:
      self._connection.send(('close', ()))
    except (BrokenPipeError, OSError):
      pass
    self._process.join(timeout=5)
    if self._process.is_alive():
      self._process.terminate()


class BatchedEnvironment:
  """`num_envs` environments made by `make_environment(index)`, on `num_workers` processes."""

  def __init__(self, make_environment, num_envs, num_workers=0, info=None):
    """Builds the environments.

    Args:
      make_environment: Picklable callable, index -> dm_env environment.
      num_envs: Number of environments.
      num_workers: Worker processes; 0 steps everything in this process.
      info: Optional picklable callable, env -> dict of floats, evaluated after every step (for
        example the speed along the command); the latest values are in `self.info`, batched.
    """
    if num_envs < 1:
      raise ValueError(f'num_envs must be at least 1, got {num_envs}.')
    if num_workers < 0:
      raise ValueError(f'num_workers must be >= 0, got {num_workers}.')
    self.num_envs = num_envs
    probe = make_environment(0)
    self._observation_spec, self._action_spec = probe.observation_spec(), probe.action_spec()
    probe.close()
    slices = np.array_split(np.arange(num_envs), max(1, min(num_workers, num_envs)))
    if num_workers == 0:
      self._groups = [_LocalGroup(make_environment, range(num_envs), info)]
      self._splits = [num_envs]
    else:
      # spawn, not fork: the parent may hold torch threads and OpenGL contexts.
      context = mp.get_context('spawn')
      self._groups = [_RemoteGroup(context, make_environment, list(s), info) for s in slices]
      self._splits = [len(s) for s in slices]
    self._offsets = np.cumsum([0] + self._splits)
    self._local = num_workers == 0
    self.info = {}

  def _run(self, command, *arguments):
    """Runs `command` on every group (remote ones concurrently); returns their results."""
    if self._local:
      return [getattr(self._groups[0], command)(*(a[0] for a in arguments))]
    for i, group in enumerate(self._groups):
      group.send(command, *(a[i] for a in arguments))
    return [group.receive() for group in self._groups]

  def _gather(self, results):
    timesteps, infos = zip(*results)
    self.info = {k: np.concatenate([i[k] for i in infos]) for k in infos[0]}
    return _concat(timesteps)

  def reset(self):
    return self._gather(self._run('reset'))

  def step(self, actions):
    actions = np.asarray(actions, dtype=np.float64)
    if actions.shape != (self.num_envs,) + self._action_spec.shape:
      raise ValueError(f'Expected actions of shape {(self.num_envs,) + self._action_spec.shape}, '
                       f'got {actions.shape}.')
    chunks = [actions[a:b] for a, b in zip(self._offsets[:-1], self._offsets[1:])]
    return self._gather(self._run('step', chunks))

  def call(self, function):
    """Returns `[function(env) for env in envs]`; `function` must be picklable."""
    results = self._run('call', [function] * len(self._groups))
    return [r for part in results for r in part]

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
