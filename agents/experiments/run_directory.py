"""A training run's folder: its lock, checkpoint, policy file and logs.

Every method trains through one `RunDirectory`, so the rules are written once: a second run in
the same folder is refused while the first holds the lock, an existing checkpoint needs
`--resume` and `--resume` needs a checkpoint, a checkpoint made by another run is refused, a
resumed run's CSV logs lose the rows written after its checkpoint (a fresh run's old logs go), so
their steps always increase, temporary files of a write killed midway are removed, and
`--learner=name=value` overrides are parsed against the method's config dataclass.
"""

import errno
import fcntl
import os

from agents.utils import checkpointing
from agents.utils import files
from agents.utils import loggers

CHECKPOINT = 'checkpoint.pt'
POLICY = 'policy.pt'
_LOCK = '.lock'


def default_path(task, agent, seed):
  """runs/TASK_AGENT_sSEED, where a run goes unless told otherwise."""
  return os.path.join('runs', f'{task}_{agent}_s{seed}')


class RunDirectory:
  """The folder of one run; use it as a context manager, which holds its lock.

  Args:
    path: The folder.
    resume: Whether an existing checkpoint is continued (else it is an error to find one).
  """

  def __init__(self, path, resume=False):
    self.path = path
    self.resume = resume
    self._lock_file = None
    self.start_steps = None  # The restored checkpoint's step count; None on a fresh start.

  def __enter__(self):
    self._create()
    self._lock()
    files.remove_stale_temporaries(self.path)  # Safe: no other run writes here while we hold it.
    exists = os.path.exists(self.checkpoint_path)
    if exists != self.resume:
      self._unlock()
      if exists:
        raise ValueError(f'{self.checkpoint_path} exists: pass --resume to continue that run, or '
                         'choose another --workdir.')
      raise ValueError(f'--resume, but there is no checkpoint at {self.checkpoint_path}: start '
                       'the run without --resume (from step 0).')
    return self

  def __exit__(self, *unused):
    self._unlock()

  def _create(self):
    # Before anything starts: a folder that cannot be made is one line, not a traceback.
    if os.path.exists(self.path) and not os.path.isdir(self.path):
      raise ValueError(f'{self.path} is a file, not a folder: choose another --workdir.')
    try:
      os.makedirs(self.path, exist_ok=True)
    except OSError as e:
      reason = e.strerror + (f' ({e.filename})' if e.filename not in (None, self.path) else '')
      raise ValueError(f'Cannot create the workdir {self.path}: {reason}. Choose another '
                       '--workdir.') from None

  def _lock(self):
    # flock is released by the kernel when the holder dies, so a killed run leaves no stale lock.
    try:
      self._lock_file = open(self.file(_LOCK), 'a+')
    except OSError as e:  # A folder we may not write to (permissions, a read-only disk).
      raise ValueError(f'Cannot write in the workdir {self.path}: {e.strerror}. Choose another '
                       '--workdir.') from None
    try:
      fcntl.flock(self._lock_file, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as e:
      if e.errno not in (errno.EAGAIN, errno.EACCES):
        raise
      self._lock_file.seek(0)
      holder = self._lock_file.read().strip() or 'another process'
      self._lock_file.close()
      self._lock_file = None
      raise ValueError(f'{self.path} is in use by a run in process {holder}; wait for it to '
                       'end, or choose another --workdir.') from None
    self._lock_file.seek(0)
    self._lock_file.truncate()
    self._lock_file.write(str(os.getpid()))
    self._lock_file.flush()

  def _unlock(self):
    if self._lock_file is not None:
      self._lock_file.close()  # Closing releases the flock.
      self._lock_file = None

  def file(self, name):
    """The path of `name` inside the run's folder."""
    return os.path.join(self.path, name)

  @property
  def checkpoint_path(self):
    return self.file(CHECKPOINT)

  @property
  def policy_path(self):
    return self.file(POLICY)

  def restore(self, description):
    """The checkpoint's state when resuming, else None; refuses one made by another run.

    `description` is what defines the run (task, network, settings): a checkpoint saved with a
    different one is refused rather than continued with the wrong settings.
    """
    if not (self.resume and os.path.exists(self.checkpoint_path)):
      return None
    state = checkpointing.load(self.checkpoint_path)
    if state.get('run') != description:
      raise checkpointing.CheckpointError(
          f'{self.checkpoint_path} belongs to a different run: {state.get("run")}, not '
          f'{description}.')
    counter = state.get('counter')
    if not (isinstance(counter, dict) and isinstance(counter.get('steps', 0), int)):
      raise checkpointing.CheckpointError(f'{self.checkpoint_path} has no valid step counter.')
    self.start_steps = counter.get('steps', 0)
    updates = state.get('updates', (state.get('learner') or {}).get('num_updates', '?'))
    print(f'resumed at step {self.start_steps} (update {updates})', flush=True)
    return state

  def checkpointer(self, description, state_fn, interval_seconds):
    """A Checkpointer that saves `{'run': description, **state_fn()}` to the checkpoint."""
    return checkpointing.Checkpointer(self.checkpoint_path,
                                      lambda: dict(state_fn(), run=description), interval_seconds)

  def logger(self, label, *others):
    """A logger writing LABEL.csv here (and TensorBoard when installed), plus `others`.

    Call it after `restore`: rows past the checkpoint's step (all rows, on a fresh start) are
    dropped first, since the run writes those steps again.
    """
    path = self.file(f'{label}.csv')
    loggers.trim_csv(path, self.start_steps)
    return loggers.Dispatcher(loggers.CSVLogger(path), *others,
                              loggers.make_tensorboard_logger(self.file('tb'), label))
