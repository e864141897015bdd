"""agents/utils/loggers.py: CSV logs and their trimming on resume, the progress bar, the
dispatcher."""

import csv
import io
import os
import sys
import threading

import pytest

from agents.utils import loggers


def test_csv_logger_appends_across_restarts_with_one_header(tmp_path):
  path = str(tmp_path / 'log.csv')
  first = loggers.CSVLogger(path)
  first.write({'steps': 1, 'episode_return': 2.5})
  first.close()
  second = loggers.CSVLogger(path)
  second.write({'steps': 2, 'episode_return': 3.5})
  second.close()
  rows = list(csv.DictReader(open(path)))
  assert [r['steps'] for r in rows] == ['1', '2']
  assert list(rows[0]) == ['steps', 'episode_return']
  assert open(path).read().count('steps') == 1


def test_csv_logger_widens_for_a_key_that_appears_later(tmp_path):
  path = str(tmp_path / 'log.csv')
  logger = loggers.CSVLogger(path)
  logger.write({'steps': 1, 'loss': 0.5})
  logger.write({'steps': 2, 'loss': 0.4, 'goto_success': 0.3})
  logger.write({'steps': 3, 'loss': 0.3})
  logger.close()
  rows = list(csv.DictReader(open(path)))
  assert [(r['steps'], r['goto_success']) for r in rows] == [('1', ''), ('2', '0.3'), ('3', '')]
  assert os.listdir(tmp_path) == ['log.csv']  # Rewritten in place, no temporary left.
  assert loggers.trim_csv(path, 2) == 1


def test_progress_bar_shows_steps_rate_return_and_speed():
  stream = io.StringIO()
  bar = loggers.ProgressBar(total_steps=1000, stream=stream, interval=0.0)
  bar.write({'steps': 250, 'episode_return': 40.0, 'speed': 1.25})
  bar.close()
  line = stream.getvalue().strip().splitlines()[-1]
  assert '[######' in line and '250/1.0k steps' in line
  assert 'steps/s' in line and 'return 40.0' in line and 'speed 1.25 m/s' in line


def test_dispatcher_writes_to_every_logger_and_skips_missing_ones():
  class Memory(loggers.Logger):
    def __init__(self):
      self.rows = []

    def write(self, values):
      self.rows.append(values)

  a, b = Memory(), Memory()
  loggers.Dispatcher(a, None, b).write({'x': 1})
  assert a.rows == b.rows == [{'x': 1}]


def _rows(path):
  with open(path, newline='') as f:
    return list(csv.DictReader(f))


def test_resume_drops_log_rows_past_the_checkpoint_and_a_torn_line(tmp_path):
  path = str(tmp_path / 'episodes.csv')
  with open(path, 'w') as f:
    f.write('episode_return,steps\n1.0,100\n2.0,200\n3.0,300\n4.0,40')  # Torn last line.
  assert loggers.trim_csv(path, 200) == 2
  assert [row['steps'] for row in _rows(path)] == ['100', '200']
  assert loggers.trim_csv(path, None) == 2 and not os.path.exists(path)  # A fresh start.


def test_a_log_within_the_limits_is_trimmed_row_by_row(tmp_path):
  path = str(tmp_path / 'log.csv')
  with open(path, 'w', newline='') as f:
    f.write('steps,note\r\n1,"two\nlines"\r\n2,b\r\n3,c\r\n4,tor')
  assert loggers.trim_csv(path, 2) == 2
  assert open(path, newline='').read() == 'steps,note\r\n1,"two\nlines"\r\n2,b\r\n'
  assert loggers.trim_csv(path, 5) == 0


def test_progress_bar_eta_comes_from_the_current_rate(monkeypatch):
  clock = [1000.0]
  monkeypatch.setattr(loggers.time, 'time', lambda: clock[0])
  stream = io.StringIO()
  # Resumed at 500k of 1M steps after a slow start; then 1,000 steps/s.
  bar = loggers.ProgressBar(1_000_000, initial_steps=500_000, stream=stream, interval=0.0)
  bar.restore({'episode_return': 400.0})
  clock[0] += 300.0  # Start-up (workers, loading) before the first episode ends.
  for i in range(1, 31):
    clock[0] += 1.0
    bar.write({'steps': 500_000 + 1000 * i, 'episode_return': 10.0})
  line = stream.getvalue().strip().splitlines()[-1]
  assert 'ETA 8 min' in line, line  # 470k steps left at 1k steps/s, not 999 min.
  assert 'return 2' in line and float(line.split('return ')[1].split()[0]) > 200  # Not 10.
  bar.write({'steps': 1_000_100})  # Past the end: never "-0 min".
  bar.close()
  assert 'ETA 0 s' in stream.getvalue().strip().splitlines()[-1]
  assert '-' not in ''.join(l.split('ETA')[1] for l in stream.getvalue().splitlines())


def test_a_row_at_the_row_limit_is_read_and_one_character_more_is_refused(tmp_path):
  path = str(tmp_path / 'log.csv')
  header = 'steps,note\n'
  for length, refused in ((loggers.MAX_ROW_CHARS, False), (loggers.MAX_ROW_CHARS + 1, True)):
    row = '1,' + 'x' * (length - 3) + '\n'  # `length` characters with its newline.
    assert len(row) == length
    with open(path, 'w', newline='') as f:
      f.write(header + row)
    if refused:
      with pytest.raises(ValueError, match='longer than 65,536 characters'):
        loggers.trim_csv(path, 5)
    else:
      assert loggers.trim_csv(path, 5) == 0


def test_a_log_at_the_size_limit_is_read_and_one_byte_more_is_refused(tmp_path):
  path = str(tmp_path / 'log.csv')
  with open(path, 'wb') as f:  # Sparse zeros: at the limit it is read, and refused as no CSV.
    f.truncate(loggers.MAX_LOG_BYTES)
  with pytest.raises(ValueError, match='longer than 65,536 characters'):
    loggers.trim_csv(path, 5)
  with open(path, 'r+b') as f:
    f.truncate(loggers.MAX_LOG_BYTES + 1)
  with pytest.raises(ValueError, match='past the limit of 1,073,741,824'):
    loggers.trim_csv(path, 5)


def test_the_tensorboard_logger_writes_scalars_where_tensorboard_is_installed(tmp_path):
  event_accumulator = pytest.importorskip(
      'tensorboard.backend.event_processing.event_accumulator',
      reason="tensorboard is the '[tensorboard]' extra")
  logger = loggers.make_tensorboard_logger(str(tmp_path / 'tb'), 'episodes')
  for steps, episode_return in ((10, 1.0), (20, 2.5)):
    logger.write({'steps': steps, 'episode_return': episode_return, 'note': 'not a number'})
  logger.close()
  events = event_accumulator.EventAccumulator(str(tmp_path / 'tb'))
  events.Reload()
  assert events.Tags()['scalars'] == ['episodes/episode_return']
  assert [(e.step, e.value) for e in events.Scalars('episodes/episode_return')] == [(10, 1.0),
                                                                                     (20, 2.5)]


def test_without_tensorboard_a_run_logs_csv_alone(tmp_path, monkeypatch):
  import torch.utils  # pylint: disable=g-import-not-at-top
  monkeypatch.delattr(torch.utils, 'tensorboard', raising=False)
  monkeypatch.setitem(sys.modules, 'torch.utils.tensorboard', None)  # Its import fails.
  assert loggers.make_tensorboard_logger(str(tmp_path / 'tb'), 'episodes') is None
  assert not os.path.exists(tmp_path / 'tb')


def test_a_failed_tensorboard_writer_thread_leaves_its_report_to_the_main_thread(tmp_path,
                                                                                monkeypatch):
  # The whole path, a full disk, is tests/agents/test_run.py's real-full-disk test.
  pytest.importorskip('tensorboard')
  reported = []
  monkeypatch.setattr(loggers, '_default_excepthook', reported.append)
  before = set(loggers._WRITER_THREADS)  # pylint: disable=protected-access
  logger = loggers.TensorBoardLogger(str(tmp_path), 'train')
  try:
    [writer] = set(loggers._WRITER_THREADS) - before  # pylint: disable=protected-access
    other = threading.Thread(target=lambda: None)
    for thread in (writer, other):
      threading.excepthook(threading.ExceptHookArgs((OSError, OSError(28, 'full'), None, thread)))
    assert [args.thread for args in reported] == [other]  # The writer's is left to its caller.
  finally:
    logger.close()
