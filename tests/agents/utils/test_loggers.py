"""Loggers and counters."""

import csv
import io
import os

from agents.utils import counting
from agents.utils import loggers


def test_counter_adds_into_its_parent_under_a_prefix():
  parent = counting.Counter()
  child = counting.Counter(parent, prefix='actor_')
  child.increment(steps=3)
  child.increment(steps=2, episodes=1)
  assert child.get_counts() == {'steps': 5, 'episodes': 1}
  assert parent.get_counts() == {'actor_steps': 5, 'actor_episodes': 1}
  restored = counting.Counter()
  restored.restore(child.save())
  assert restored.get_counts() == child.get_counts()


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
