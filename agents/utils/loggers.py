"""Loggers: each takes one dict per `write`, so terminal, CSV and TensorBoard are interchangeable."""

import collections
import csv
import itertools
import math
import os
import sys
import threading
import time
import weakref

from agents.utils import files

# The largest CSV log a resumed run reads and trims, and its longest row. A row is about 150
# characters (learner.csv; episodes.csv 72), a 380k-step SAC run's two logs 350 kB: 1 GiB is some
# billions of steps. Rows are read one at a time, so memory is bounded by the row, not the file.
MAX_LOG_BYTES = 1 << 30
MAX_ROW_CHARS = 1 << 16


def _rows(f, path):
  """The CSV rows of the open file `f`, each refused before it is built if past MAX_ROW_CHARS."""
  read = [0, 0]  # Characters of the row being read, and the lines so far.

  def lines():
    while True:
      line = f.readline(MAX_ROW_CHARS + 1 - read[0])  # A quoted newline continues a row.
      if not line:
        return
      read[0] += len(line)
      read[1] += 1
      if read[0] > MAX_ROW_CHARS:
        raise ValueError(f'{path}: the row at line {read[1]} is longer than {MAX_ROW_CHARS:,} '
                         'characters, the limit of a log row (MAX_ROW_CHARS in '
                         'agents/utils/loggers.py); this is not a locogen log.')
      yield line
  try:
    for row in csv.reader(lines()):
      read[0] = 0
      yield row
  except csv.Error as e:  # A NUL byte, say.
    raise ValueError(f'{path}: line {read[1]} is not CSV ({e}); this is not a locogen '
                     'log.') from None


def _torn(path):
  """Whether the file at `path` ends within a line (a kill mid-write)."""
  with open(path, 'rb') as f:
    if f.seek(0, os.SEEK_END) == 0:
      return False
    f.seek(-1, os.SEEK_END)
    return f.read(1) != b'\n'


def _check_size(path):
  size = os.path.getsize(path)
  if size > MAX_LOG_BYTES:
    raise ValueError(f'{path} is {size:,} bytes, past the limit of {MAX_LOG_BYTES:,} for a log '
                     'that a resumed run reads (MAX_LOG_BYTES in agents/utils/loggers.py); move it '
                     'away to resume.')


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
        self._fields = next(_rows(f, path), None)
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
    width = len(self._fields)
    with open(self._path, newline='') as f, files.atomic_path(self._path) as temporary:
      with open(temporary, 'w', newline='') as out:  # Row by row: memory is one row's.
        writer = csv.writer(out)
        writer.writerow(fields)
        rows = _rows(f, self._path)
        next(rows, None)  # The old header.
        for row in rows:
          writer.writerow(row[:width] + [''] * (len(fields) - len(row[:width])))
    self._fields, self._writer = fields, None
    self._file = open(self._path, 'a', newline='')

  def close(self):
    self._file.close()


def _kept_rows(path, header, column, max_steps, torn, counts):
  """The rows after `header` whose `column` is at most `max_steps` (the last one not, if `torn`).

  Adds the rows read and those kept to `counts`.
  """
  with open(path, newline='') as f:
    rows = _rows(f, path)
    next(rows, None)
    previous = None
    for row in itertools.chain(rows, [None]):  # One row behind, to know which is the last.
      if previous is not None and (row is not None or not torn):
        try:
          keep = len(previous) == len(header) and float(previous[column]) <= max_steps
        except ValueError:
          keep = False
        if keep:
          counts[1] += 1
          yield previous
      if row is not None:
        counts[0] += 1
      previous = row


def trim_csv(path, max_steps, key='steps'):
  """Keeps the rows of CSV file `path` whose `key` is at most `max_steps`; returns how many went.

  A resumed run calls it with its checkpoint's step count, so the rows written after that
  checkpoint (which the run now does again) are not kept twice and the steps always increase. A
  torn last line, from a kill mid-write, goes too. With `max_steps=None` the file is removed
  (its rows counted by their line ends, unparsed). Otherwise it is read row by row, and refused
  (ValueError) past MAX_LOG_BYTES or with a row past MAX_ROW_CHARS.
  """
  if not os.path.exists(path):
    return 0
  torn = _torn(path)
  if max_steps is None:  # A fresh start: every row goes, counted by its line end, unparsed.
    with open(path, 'rb') as f:
      lines = sum(chunk.count(b'\n') for chunk in iter(lambda: f.read(1 << 20), b''))
    os.remove(path)
    return max(lines + torn - 1, 0)
  _check_size(path)
  with open(path, newline='') as f:
    header = next(_rows(f, path), None)
  if header is None:
    os.remove(path)
    return 0
  if key not in header:
    return 0
  counts = [0, 0]  # Rows read, rows kept.
  for _ in _kept_rows(path, header, header.index(key), max_steps, torn, counts):
    pass
  if counts[1] < counts[0]:
    with files.atomic_path(path) as temporary:
      with open(temporary, 'w', newline='') as out:
        writer = csv.writer(out)
        writer.writerow(header)
        writer.writerows(_kept_rows(path, header, header.index(key), max_steps, torn, [0, 0]))
  return counts[0] - counts[1]


# TensorBoard's writer threads. One that fails (a full disk) keeps its error for the main
# thread's next write, which raises it and reports it in one line; the traceback that the thread
# also prints would be a second report of the same error.
_WRITER_THREADS = weakref.WeakSet()
_default_excepthook = threading.excepthook


def _excepthook(args):
  if args.thread not in _WRITER_THREADS:
    _default_excepthook(args)


class TensorBoardLogger(Logger):
  """Writes scalars to TensorBoard, keyed by the counter `step_key`."""

  def __init__(self, logdir, label, step_key='steps'):
    from torch.utils import tensorboard  # pylint: disable=g-import-not-at-top
    before = set(threading.enumerate())
    self._writer = tensorboard.SummaryWriter(logdir)
    _WRITER_THREADS.update(set(threading.enumerate()) - before)
    threading.excepthook = _excepthook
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
