"""`BatchedEnvironment` with its environments on Ray actors, which may be on other machines.

`RayBatchedEnvironment` is a `vector_env.BatchedEnvironment` in all but where the environments
live: the same stacked timesteps and info, the same reset after LAST, the same action checks and
errors. Each actor owns a contiguous slice of the environments, steps it with the group class
the worker processes use, and returns numpy batches; the learner stays in the driver. The same
seeds give the same episodes as local workers.

A killed actor is restarted by Ray (up to `max_restarts` times). The step that finds it gone
ends each episode its environments were in with a truncation (LAST, reward 0, discount 1, the
previous observation and info: a step that moved nothing), and the next step returns their
FIRST timesteps, as after any LAST; one warning line names the actor and its log. Environments
that had just ended an episode get their FIRST timestep at once. A restarted actor draws new
random streams, so it does not replay the run's first episodes. An actor that cannot be
restarted raises `vector_env.WorkerError`, as a dead worker process does.

Ray is an optional extra (`pip install -e '.[distributed]'`): this module imports it only when
an environment is built.
"""

import os
import pickle
import signal
import sys
import threading
import traceback
import uuid

import dm_env
import numpy as np

from agents.envs import vector_env

INSTALL = "pip install -e '.[distributed]'"
MAX_RESTARTS = 10  # Per actor: a node lost now and then is survived; a crash loop ends the run.


def ray_module():
  """The `ray` module, or an ImportError that says how to install it."""
  try:
    import ray  # pylint: disable=g-import-not-at-top
  except ImportError as e:
    raise ImportError(f'--actors=ray needs Ray, which is not installed: {INSTALL}') from e
  return ray


def connect(address=None):
  """Joins Ray unless this process already has: `address` 'auto' joins the cluster that `ray
  start` made on this machine (or any address `ray.init` takes); None or '' starts a local Ray
  on this machine's CPUs."""
  ray = ray_module()
  if ray.is_initialized():
    return ray
  # ray.init sets its own SIGTERM handler (sys.exit); run.py's, which saves the run, must stay.
  stops = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]
  main = threading.current_thread() is threading.main_thread()
  handlers = {s: signal.getsignal(s) for s in stops} if main else {}
  try:
    ray.init(address=address or None)
  except ConnectionError as e:  # No cluster at that address: a mistake in the command.
    raise ValueError(f'Cannot join Ray at --ray_address={address} ({e}); start a cluster with '
                     '`ray start --head` (BUILD_NOTES.md, "Running on a cluster").') from e
  finally:
    for stop, handler in handlers.items():
      signal.signal(stop, handler)
  return ray


class _Group(vector_env.LocalGroup):
  """The worker processes' group, able to start again after its actor was restarted."""

  def __init__(self, make_environment, indices, info=None):
    super().__init__(make_environment, indices, info)
    self._held = None  # FIRST timesteps that the next step returns instead of stepping.

  def reset(self):
    self._held = None
    return super().reset()

  def recover(self, mid_episode):
    """Resets every environment with new random streams; returns their FIRST timesteps.

    The driver ends the `mid_episode` environments' episodes with a truncation now, so their
    FIRST timesteps are held for the next step, whose actions they ignore, as after a LAST.
    """
    for env in self.envs:  # Fresh entropy: seeded again, they would replay the first episodes.
      seed = np.random.SeedSequence().generate_state(4)
      vector_env.set_random_state(env, np.random.RandomState(seed).get_state())
    firsts = [env.reset() for env in self.envs]
    self._held = [first if mid else None for first, mid in zip(firsts, mid_episode)]
    return self._with_info(firsts)

  def step(self, actions):
    held, self._held = self._held, None
    if held is None:
      return super().step(actions)
    return self._with_info([env.step(a) if first is None else first
                            for env, a, first in zip(self.envs, actions, held)])


class EnvironmentActor:
  """A Ray actor (made with `ray.remote` when needed) that owns one slice of environments.

  Every reply is `(process, status, result)`. `process` (node, pid, a fresh id) names the
  process that replied, so the driver sees a restart even when no call failed. A command
  addressed to an earlier process is refused with status 'restarted', so a restarted actor never
  steps environments that were not reset. Status 'error' carries `(error, traceback)`.
  """

  def __init__(self, make_environment, indices, info):
    node = ray_module().util.get_node_ip_address()  # As Ray's logs and `ray logs` name nodes.
    self._process = (node, os.getpid(), uuid.uuid4().hex)
    self._group = self._failure = None
    try:
      self._group = _Group(make_environment, indices, info)
    except Exception as error:  # pylint: disable=broad-except
      # Reported as the reply to every command: raised in Ray, it would restart the actor.
      self._failure = _picklable(error, traceback.format_exc())

  def run(self, process, command, argument):
    if process is not None and process != self._process:
      return self._process, 'restarted', None
    if self._group is None:
      return self._process, 'error', self._failure
    try:
      return self._process, 'ok', getattr(self._group, command)(*argument)
    except Exception as error:  # pylint: disable=broad-except
      return self._process, 'error', _picklable(error, traceback.format_exc())

  def close(self):
    if self._group is not None:
      self._group.close()


def _picklable(error, trace):
  try:
    pickle.dumps(error)
  except Exception:  # pylint: disable=broad-except
    error = RuntimeError(f'{type(error).__name__}: {error}')
  return error, trace


def _where(mask, a, b):
  """`a` where `mask` (one value per environment), else `b`."""
  return np.where(mask.reshape(mask.shape + (1,) * (np.ndim(a) - 1)), a, b)


class _ActorGroup:
  """The driver's side of one `EnvironmentActor`: a group as vector_env's `ProcessGroup` is."""

  in_process = False

  def __init__(self, actor_class, make_environment, indices, info, number, max_restarts):
    self._number, self._indices = number, list(indices)
    self.num_envs = len(self._indices)
    self._max_restarts = max_restarts
    self.actor = actor_class.remote(make_environment, self._indices, info)
    self._process = None  # The actor process that replied last.
    self._latest = None  # This slice's latest (timestep, info), for truncating its episodes.
    self._recover = False  # Restarted during a `call`: the next step starts new episodes.
    self._pending = None
    self.restarts = 0

  def _name(self, process=None):
    where = '' if process is None else f', pid {process[1]} on {process[0]}'
    return (f'Environment actor {self._number} (environments {self._indices[0]}-'
            f'{self._indices[-1]}{where})')

  def _mid_episode(self):
    if self._latest is None:
      return np.zeros(len(self._indices), bool)
    return self._latest[0].step_type != dm_env.StepType.LAST

  def _submit(self, process, command, argument):
    if command == 'step' and self._recover:
      command, argument = 'recover', (self._mid_episode(),)
    self._pending = (command, argument, self.actor.run.remote(process, command, argument))

  def send(self, command, *argument):
    self._submit(self._process, command, argument)

  def discard_reply(self, timeout=10.0):
    """Nothing to read: each Ray call has its own reply, so none can be taken for another's."""
    del timeout
    self._pending = None
    return True

  def _truncate(self, mid_episode, first):
    """The slice's timesteps after a restart: a truncation where an episode was cut short."""
    (timestep, info), (reset, reset_info) = self._latest, first
    step_type = np.where(mid_episode, dm_env.StepType.LAST, reset.step_type).astype(np.int8)
    observation = {k: _where(mid_episode, v, reset.observation[k])
                   for k, v in timestep.observation.items()}
    ones = np.ones(len(step_type))
    return (dm_env.TimeStep(step_type, 0 * ones, ones, observation),
            {k: _where(mid_episode, v, reset_info[k]) for k, v in info.items()})

  def receive(self):
    ray = ray_module()
    command, argument, reference = self._pending
    lost = None
    for _ in range(self._max_restarts + 2):
      try:
        process, status, result = ray.get(reference)
      except ray.exceptions.RayActorError as error:
        process, status, result = None, 'lost', error
      if status in ('ok', 'error'):
        break
      lost = lost or (self._process, result)
      if command == 'step':  # Its environments start new episodes: see the module's docstring.
        command, argument = 'recover', (self._mid_episode(),)
      self._submit(None, command, argument)  # None: whichever process the actor now has.
      command, argument, reference = self._pending
    else:
      raise vector_env.WorkerError(
          f'{self._name(lost[0])} is lost and was not restarted ({_first_line(result)}); '
          'its environments are lost.')
    self._pending = None
    if lost is not None:
      self._restarted(lost, process, command)
    self._process = process
    if status == 'error':
      error, trace = result
      vector_env.reraise(error, trace, self._name(process))
    if command == 'recover':
      result = result if self._latest is None else self._truncate(argument[0], result)
    # After a restart found by a `call`, the environments were not reset: the next step does.
    self._recover = command == 'call' and (self._recover or lost is not None)
    if command in ('reset', 'step', 'recover'):
      self._latest = result
    return result

  def _restarted(self, lost, process, command):
    """Says once, on stderr, what became of the actor and of its episodes."""
    self.restarts += 1
    old, why = lost
    cause = '' if why is None else f' ({_first_line(why)})'
    what = ('was unreachable' + cause if process == old else
            f'died{cause} and was restarted as pid {process[1]} on {process[0]}')
    log = ('' if old is None else f' Its log: /tmp/ray/session_latest/logs/worker-*-{old[1]}.err '
           f'on {old[0]}.')
    episodes = ('its environments start new episodes' if command == 'reset' else
                'its episodes in progress end here, truncated, and its environments start new ones')
    print(f'warning: {self._name(old)} {what}: {episodes}.{log}', file=sys.stderr, flush=True)


def _first_line(error, length=160):
  line = (str(error).splitlines() or [''])[0]
  return f'{type(error).__name__}: {line if len(line) <= length else line[:length] + "..."}'


class RayBatchedEnvironment(vector_env.BatchedEnvironment):
  """`num_envs` environments made by `make_environment(index)`, on `num_actors` Ray actors."""

  def __init__(self, make_environment, num_envs, num_actors=None, info=None, address=None,
               max_restarts=MAX_RESTARTS, cpus_per_actor=1.0):
    """Builds the environments.

    Args:
      make_environment: Picklable callable, index -> dm_env environment; every machine of the
        cluster must be able to import what it names (install locogen on each).
      num_envs: Number of environments.
      num_actors: Ray actors; default one per CPU of the cluster, at most `num_envs`.
      info: As in `BatchedEnvironment`.
      address: Ray's address, as `connect` takes it. Ignored when this process has joined Ray
        already.
      max_restarts: How often Ray restarts each actor after it dies.
      cpus_per_actor: CPUs Ray reserves for each actor.
    """
    if num_envs < 1:
      raise ValueError(f'num_envs must be at least 1, got {num_envs}.')
    if num_actors is not None and num_actors < 1:
      raise ValueError(f'--num_actors must be at least 1, got {num_actors}.')
    ray = connect(address)
    cpus = ray.cluster_resources().get('CPU', 0)
    if num_actors is None:
      num_actors = max(1, int(cpus // cpus_per_actor))
    num_actors = min(num_actors, num_envs)
    if num_actors * cpus_per_actor > cpus:
      # Ray would wait for CPUs that never come.
      raise ValueError(f'--num_actors={num_actors} needs {num_actors * cpus_per_actor:g} CPUs; '
                       f'the Ray cluster has {cpus:g}.')
    probe = make_environment(0)
    specs = probe.observation_spec(), probe.action_spec()
    probe.close()
    actor_class = ray.remote(
        num_cpus=cpus_per_actor, max_restarts=max_restarts, max_task_retries=0)(EnvironmentActor)
    slices = np.array_split(np.arange(num_envs), num_actors)
    # A batch of actor groups: BatchedEnvironment's checks, errors and batching all run as they
    # do for worker processes.
    super().__init__([_ActorGroup(actor_class, make_environment, s.tolist(), info, number,
                                  max_restarts) for number, s in enumerate(slices)], *specs)

  @property
  def actors(self):
    """The Ray actor handles, in the order of their slices (for fault drills)."""
    return [group.actor for group in self._groups]

  @property
  def restarts(self):
    """How often this batch found an actor restarted (or unreachable for a while)."""
    return sum(group.restarts for group in self._groups)

  def close(self):
    ray = ray_module()
    closing = [group.actor.close.remote() for group in self._groups]
    try:  # All at once, rather than one actor after another.
      ray.wait(closing, num_returns=len(closing), timeout=5.0)
    except Exception:  # pylint: disable=broad-except
      pass
    for group in self._groups:
      ray.kill(group.actor, no_restart=True)
