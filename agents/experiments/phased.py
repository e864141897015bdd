"""The one procedure of the phased methods: a learner whose step is one phase, run to its end.

A phased method (block_alternate's cycles, distill's planner labels) declares `Learner`, a
subclass of `phased.Learner`: its phases, what one phase does, what its checkpoint holds and its
policy file. `train` runs every such learner the same way, as `training.run_loop` runs a
builder's: it restores the run's checkpoint (`--resume`), shows the progress bar, logs the row
each phase returns to LOG.csv, writes the checkpoint and then the policy file (each atomically)
after every phase, and closes what the learner opened, at the end or on an error.

A run killed between two phases goes on from the last one done. A learner whose state can be
resumed at any point (`mid_phase`: distill's labels) is also checkpointed every
`checkpoint_interval` seconds within a phase, and when the run stops by an error.
"""

import abc
import contextlib
import numbers
import time
from typing import Callable, Optional, Tuple

import torch

from agents.experiments import training
from agents.utils import loggers


class Learner(abc.ABC):
  """A phased method's learner, after Acme's: `step` runs one phase, `save`/`restore` its state.

  It is made as `Learner(config, run, resources)`: it makes its networks and opens what its
  phases share (environments, label collectors), handing each one's `close` to `resources`, the
  `contextlib.ExitStack` that `train` closes at the end.

  Attributes:
    LOG: The label of the run's CSV log, LOG.csv.
    mid_phase: Whether a checkpoint made during a phase (`step`'s `checkpoint()`, an error)
      resumes it where it stopped; else the run is checkpointed only between phases.
    description: What defines the run (task, settings): a checkpoint made with another is
      refused.
    num_phases: How many phases the whole run has.
    metadata: What the policy file records of the run, its log included.
  """
  LOG = None
  mid_phase = False

  def __init__(self, config, run):
    self.config, self.run = config, run
    self.metadata = dict(training.policy_metadata(config, run),
                         training_log=run.file(self.LOG + '.csv'))
    self.started = time.time()  # Less the checkpoint's wall_seconds, when resumed (`train`).
    self.description, self.num_phases = {}, 0

  def wall_seconds(self) -> float:
    """Seconds the run has taken so far, across resumes."""
    return time.time() - self.started

  @abc.abstractmethod
  def restore(self, state: dict) -> int:
    """Continues from a checkpoint's state (`save`'s); returns how many phases were done."""

  @abc.abstractmethod
  def save(self) -> dict:
    """The checkpoint's state: tensors and plain values, with the 'counter' ({'steps': N}) and
    'updates' that a resumed run reports."""

  @abc.abstractmethod
  def progress(self) -> Tuple[int, int]:
    """(done, total) in the progress bar's unit: control steps, labels or rounds."""

  @abc.abstractmethod
  def step(self, index: int, bar: Optional[loggers.Logger],
           checkpoint: Callable[[], bool]) -> Optional[dict]:
    """Runs phase `index`; returns its row for the log (with 'steps'), or None.

    `bar` is the progress bar, or None; `checkpoint()` saves the state when
    `checkpoint_interval` seconds have passed (for a `mid_phase` learner).
    """

  @abc.abstractmethod
  def save_policy(self, path: str):
    """Writes the policy file at `path`."""


def _line(row):
  """A log row as one line: its fractions to 3 digits (numpy's too), the rest as they are."""
  return ', '.join(f'{k} {v:.3g}' if _fraction(v) else f'{k} {v}' for k, v in row.items())


def _fraction(value):
  return isinstance(value, numbers.Real) and not isinstance(value, numbers.Integral)


def run_phases(config, run, make_learner, progress=True):
  """Runs the phased learner `make_learner(config, run, resources)`; returns the policy file's
  path."""
  torch.set_num_threads(1)  # The environments' workers and the planner's threads get the cores.
  with contextlib.ExitStack() as resources:
    learner = make_learner(config, run, resources)
    state = run.restore(learner.description)
    done = 0
    if state is not None:
      done = learner.restore(state)
      learner.started = time.time() - float(state.get('wall_seconds', 0.0))
    checkpointer = run.checkpointer(learner.description, lambda: dict(
        learner.save(), wall_seconds=learner.wall_seconds()), config.checkpoint_interval)

    def save():
      checkpointer.maybe_save(force=True)
      learner.save_policy(run.policy_path)

    bar = None
    if progress:
      steps, total = learner.progress()
      bar = loggers.ProgressBar(total, steps)
      resources.callback(bar.close)
    log = run.logger(learner.LOG)  # After `restore`: it drops the rows past the checkpoint.
    resources.callback(log.close)
    try:
      for index in range(done, learner.num_phases):
        row = learner.step(index, bar, checkpointer.maybe_save)
        if row is not None:
          log.write(row)
          if progress:
            print('\n' + _line(row), flush=True)
        if bar is not None:
          bar.write({'steps': learner.progress()[0]})
        save()
    except BaseException:
      if learner.mid_phase:  # What the phase in progress has done is kept.
        save()
      raise
    if done >= learner.num_phases:  # Nothing was left to run: the files are written again.
      save()
  return run.policy_path
