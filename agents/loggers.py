"""Loggers: each takes one dict per `write`, so terminal, CSV and TensorBoard are interchangeable."""

import collections
import csv
import io
import math
import os
import sys
import time

from agents import files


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
  """Appends rows to a CSV file. Survives restarts.

  Its columns are the first row's keys; a key that first appears later widens the file (it is
  rewritten atomically with the new column, empty in the rows before), so nothing is dropped.
  """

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
    if self._fields is not None and any(k not in self._fields for k in values):
      self._widen(self._fields + [k for k in values if k not in self._fields])
    if self._writer is None:
      self._fields = self._fields or list(values)
      self._writer = csv.DictWriter(self._file, self._fields)
      if self._file.tell() == 0:
        self._writer.writeheader()
    self._writer.writerow(values)
    self._file.flush()  # A killed run keeps every row written so far.

  def _widen(self, fields):
    self._file.close()
    with open(self._path, newline='') as f:
      rows = list(csv.DictReader(f))
    text = io.StringIO()
    writer = csv.DictWriter(text, fields)
    writer.writeheader()
    writer.writerows(rows)
    files.write_text(self._path, text.getvalue())
    self._fields, self._writer = fields, None
    self._file = open(self._path, 'a', newline='')

  def close(self):
    self._file.close()


def trim_csv(path, max_steps, key='steps'):
  """Keeps the rows of CSV file `path` whose `key` is at most `max_steps`; returns how many went.

  A resumed run calls it with its checkpoint's step count, so the rows written after that
  checkpoint (which the run now does again) are not kept twice and the steps always increase. A
  torn last line, from a kill mid-write, goes too. With `max_steps=None` the file is removed.
  """
  if not os.path.exists(path):
    return 0
  with open(path, newline='') as f:
    text = f.read()
  rows = list(csv.reader(io.StringIO(text)))
  if max_steps is None or not rows:
    os.remove(path)
    return max(len(rows) - 1, 0)
  header, body = rows[0], rows[1:]
  if key not in header:
    return 0
  if body and not text.endswith('\n'):
    body = body[:-1]  # Torn by a kill mid-write.

  def keep(row):
    try:
      return len(row) == len(header) and float(row[header.index(key)]) <= max_steps
    except ValueError:
      return False
  kept = [row for row in body if keep(row)]
  if len(kept) < len(rows) - 1:
    out = io.StringIO()
    csv.writer(out).writerows([header] + kept)
    files.write_text(path, out.getvalue())
  return len(rows) - 1 - len(kept)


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


def _duration(seconds):
  if seconds < 60:
    return f'{seconds:.0f} s'
  if seconds < 5400:
    return f'{seconds / 60:.0f} min'
  return f'{seconds / 3600:.1f} h'


class ProgressBar(Logger):
  """One terminal line: a bar, steps, steps/s, mean recent return and speed (m/s), and ETA.

  It redraws in place on a terminal and prints a line every `interval` seconds otherwise (for
  log files and nohup). Each write may carry any of: steps, episode_return, speed. The rate, and
  the ETA from it, are measured over the last `window` seconds of writes, so start-up time (the
  environments' workers, a resumed run's loading) does not inflate the ETA. `state()` and
  `restore()` carry the running averages across a resume.
  """

  def __init__(self, total_steps, initial_steps=0, interval=10.0, stream=None, width=24,
               window=60.0):
    self._total = total_steps
    self._stream = stream or sys.stderr
    self._tty = self._stream.isatty()
    self._interval = 0.2 if self._tty else interval
    self._width = width
    self._window = window
    self._samples = collections.deque()  # (time, steps) of recent writes.
    self._steps = initial_steps
    self._last_draw = 0.0
    self._recent = {}

  def state(self):
    return dict(self._recent)

  def restore(self, state):
    self._recent.update({k: float(v) for k, v in dict(state or {}).items()})

  def write(self, values):
    self._steps = values.get('steps', self._steps)
    for key in ('episode_return', 'speed'):
      if key in values and not math.isnan(values[key]):
        # An exponential average over roughly the last 50 episodes.
        old = self._recent.get(key)
        self._recent[key] = values[key] if old is None else 0.98 * old + 0.02 * values[key]
    now = time.time()
    self._samples.append((now, self._steps))
    while len(self._samples) > 2 and now - self._samples[1][0] >= self._window:
      self._samples.popleft()
    if now - self._last_draw >= self._interval:
      self._last_draw = now
      self._draw(now)

  def rate(self):
    """Steps per second over the recent window, or None before there are two writes."""
    if len(self._samples) < 2:
      return None
    (t0, s0), (t1, s1) = self._samples[0], self._samples[-1]
    return (s1 - s0) / (t1 - t0) if t1 > t0 and s1 > s0 else None

  def _draw(self, now, end='\r'):
    del now
    fraction = min(1.0, max(self._steps, 0) / max(self._total, 1))
    filled = int(fraction * self._width)
    rate = self.rate()
    parts = [f'[{"#" * filled}{"." * (self._width - filled)}]',
             f'{_human(self._steps)}/{_human(self._total)} steps',
             f'{"?" if rate is None else _human(rate)} steps/s']
    if 'episode_return' in self._recent:
      parts.append(f'return {self._recent["episode_return"]:.1f}')
    if 'speed' in self._recent:
      parts.append(f'speed {self._recent["speed"]:.2f} m/s')
    remaining = max(self._total - self._steps, 0)
    if remaining == 0:
      parts.append('ETA 0 s')
    else:
      parts.append('ETA ?' if rate is None else f'ETA {_duration(remaining / rate)}')
    line = '  '.join(parts)
    self._stream.write(line + (end if self._tty else '\n'))
    self._stream.flush()

  def close(self):
    self._draw(time.time(), end='\n')
