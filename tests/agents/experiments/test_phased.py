"""agents/experiments/phased.py: the procedure of the phased methods, with a learner that counts."""

import csv
import os

import pytest

from agents.experiments import config as config_lib
from agents.experiments import phased
from agents.experiments import run_directory
from agents.utils import checkpointing


class Counting(phased.Learner):
  """Phase i adds i to a total; it can be told to fail in a phase, as a kill would."""
  LOG = 'counting'

  def __init__(self, config, run, resources, fail_at=None, mid_phase=False, opened=None):
    super().__init__(config, run)
    self.mid_phase, self.fail_at = mid_phase, fail_at
    self.description, self.num_phases = {'agent': 'counting'}, 4
    self.total, self.done = 0, 0
    opened.append('open')
    resources.callback(opened.append, 'closed')

  def restore(self, state):
    self.total, self.done = state['total'], state['done']
    return self.done

  def save(self):
    return {'total': self.total, 'done': self.done, 'counter': {'steps': self.done},
            'updates': self.done}

  def progress(self):
    return self.done, self.num_phases

  def step(self, index, bar, checkpoint):
    self.total += index
    if index == self.fail_at:
      raise KeyboardInterrupt
    self.done = index + 1
    return {'phase': index, 'total': self.total, 'steps': self.done}

  def save_policy(self, path):
    checkpointing.save({'total': self.total}, path)


def _train(workdir, resume=False, **kwargs):
  config = config_lib.TrainConfig(task='goto', agent='counting', workdir=str(workdir))
  opened = []
  with run_directory.RunDirectory(str(workdir), resume) as run:
    try:
      phased.run_phases(config, run, lambda c, r, resources: Counting(c, r, resources, opened=opened,
                                                                 **kwargs), progress=False)
    finally:
      assert opened == ['open', 'closed']  # Whatever happened, what it opened is closed.
  return checkpointing.load(os.path.join(workdir, 'checkpoint.pt'))


def _rows(workdir):
  with open(os.path.join(workdir, 'counting.csv'), newline='') as f:
    return [(int(row['phase']), int(row['total'])) for row in csv.DictReader(f)]


def test_a_run_killed_in_a_phase_resumes_from_the_last_phase_done(tmp_path):
  whole = _train(tmp_path / 'whole')
  assert (whole['done'], whole['total']) == (4, 6)
  with pytest.raises(KeyboardInterrupt):
    _train(tmp_path / 'cut', fail_at=2)
  # Saved after phase 1, not in phase 2: that phase runs again from its start.
  assert checkpointing.load(str(tmp_path / 'cut' / 'checkpoint.pt'))['total'] == 1
  assert checkpointing.load(str(tmp_path / 'cut' / 'policy.pt'))['total'] == 1
  resumed = _train(tmp_path / 'cut', resume=True)
  assert (resumed['done'], resumed['total']) == (4, 6)
  assert _rows(tmp_path / 'cut') == _rows(tmp_path / 'whole') == [(0, 0), (1, 1), (2, 3), (3, 6)]
  assert checkpointing.load(str(tmp_path / 'cut' / 'policy.pt'))['total'] == 6
  assert resumed['wall_seconds'] >= 0


def test_a_mid_phase_learner_is_saved_where_it_stopped(tmp_path):
  with pytest.raises(KeyboardInterrupt):
    _train(tmp_path / 'run', fail_at=2, mid_phase=True)
  assert checkpointing.load(str(tmp_path / 'run' / 'checkpoint.pt'))['total'] == 3


def test_a_finished_run_resumed_writes_its_files_again(tmp_path):
  _train(tmp_path / 'run')
  os.remove(tmp_path / 'run' / 'policy.pt')
  assert _train(tmp_path / 'run', resume=True)['done'] == 4
  assert checkpointing.load(str(tmp_path / 'run' / 'policy.pt'))['total'] == 6


def test_what_a_learner_opened_before_it_failed_is_closed(tmp_path):
  closed = []

  def make_learner(config, run, resources):
    resources.callback(closed.append, 'environment')
    raise ValueError('no such primitive')
  config = config_lib.TrainConfig(task='goto', agent='counting', workdir=str(tmp_path))
  with run_directory.RunDirectory(str(tmp_path)) as run:
    with pytest.raises(ValueError, match='no such primitive'):
      phased.run_phases(config, run, make_learner, progress=False)
  assert closed == ['environment']
