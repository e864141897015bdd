"""Loggers: each takes one dict per `write`, so terminal, CSV and TensorBoard are interchangeable."""

import csv
import math
import os
import sys
import time


class Logger:
  def write(self, values):
    raise NotImplementedError

  def close(self):
    pass


class Dispatcher(Logger):
  """Writes every dict to several loggers."""

  def __init__(self, *loggers):
    self._loggers = [logger for logger in loggers if logger is not None]

  def write(self, values):
    for logger in self._loggers:
      logger.write(values)

  def close(self):
    for logger in self._loggers:
      logger.close()


class CSVLogger(Logger):
  """Appends rows to a CSV file; its columns are the first row's keys. Survives restarts."""

  def __init__(self, path):
    self._path = path
    os.makedirs(os.path.dirname(path) or '.', exist_ok=True)
    self._fields = None
    if os.path.exists(path) and os.path.getsize(path) > 0:
      with open(path, newline='') as f:
        self._fields = next(csv.reader(f), None)
    self._file = open(path, 'a', newline='')
    self._writer = None

  def write(self, values):
    if self._writer is None:
      self._fields = self._fields or list(values)
      self._writer = csv.DictWriter(self._file, self._fields, extrasaction='ignore')
      if self._file.tell() == 0:
        self._writer.writeheader()
    self._writer.writerow(values)
    self._file.flush()  # A killed run keeps every row written so far.

  def close(self):
    self._file.close()


class TensorBoardLogger(Logger):
  """Writes scalars to TensorBoard, keyed by the counter `step_key`."""

  def __init__(self, logdir, label, step_key='steps'):
    from torch.utils import tensorboard  # pylint: disable=g-import-not-at-top
    self._writer = tensorboard.SummaryWriter(logdir)
    self._label, self._step_key = label, step_key

  def write(self, values):
    step = values.get(self._step_key, 0)
    for key, value in values.items():
      if isinstance(value, (int, float)) and key != self._step_key:
        self._writer.add_scalar(f'{self._label}/{key}', value, step)

  def close(self):
    self._writer.close()


def make_tensorboard_logger(logdir, label):
  """Returns a TensorBoard logger when tensorboard is installed, else None."""
  try:
    return TensorBoardLogger(logdir, label)
  except ImportError:
    return None


def _human(n):
  for unit, size in (('G', 1e9), ('M', 1e6), ('k', 1e3)):
    if abs(n) >= size:
      return f'{n / size:.1f}{unit}'
  return f'{n:.0f}'


class ProgressBar(Logger):
  """One terminal line: a bar, steps, steps/s, mean recent return and speed (m/s), and ETA.

  It redraws in place on a terminal and prints a line every `interval` seconds otherwise (for
  log files and nohup). Each write may carry any of: steps, episode_return, speed.
  """

  def __init__(self, total_steps, initial_steps=0, interval=10.0, stream=None, width=24):
    self._total = total_steps
    self._stream = stream or sys.stderr
    self._tty = self._stream.isatty()
    self._interval = 0.2 if self._tty else interval
    self._width = width
    self._start_time, self._start_steps = time.time(), initial_steps
    self._steps = initial_steps
    self._last_draw = 0.0
    self._recent = {}

  def write(self, values):
    self._steps = values.get('steps', self._steps)
    for key in ('episode_return', 'speed'):
      if key in values and not math.isnan(values[key]):
        # An exponential average over roughly the last 50 episodes.
        old = self._recent.get(key)
        self._recent[key] = values[key] if old is None else 0.98 * old + 0.02 * values[key]
    now = time.time()
    if now - self._last_draw >= self._interval:
      self._last_draw = now
      self._draw(now)

  def _draw(self, now, end='\r'):
    fraction = min(1.0, self._steps / max(self._total, 1))
    filled = int(fraction * self._width)
    rate = (self._steps - self._start_steps) / max(now - self._start_time, 1e-9)
    eta = (self._total - self._steps) / rate if rate > 0 else float('inf')
    parts = [f'[{"#" * filled}{"." * (self._width - filled)}]',
             f'{_human(self._steps)}/{_human(self._total)} steps', f'{_human(rate)} steps/s']
    if 'episode_return' in self._recent:
      parts.append(f'return {self._recent["episode_return"]:.1f}')
    if 'speed' in self._recent:
      parts.append(f'speed {self._recent["speed"]:.2f} m/s')
    parts.append(f'ETA {eta / 60:.0f} min' if math.isfinite(eta) else 'ETA ?')
    line = '  '.join(parts)
    self._stream.write(line + (end if self._tty else '\n'))
    self._stream.flush()

  def close(self):
    self._draw(time.time(), end='\n')
