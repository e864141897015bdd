"""agents/experiments/run_directory.py: a run's folder: resume checks, a workdir that cannot be
made, and the temporary files of dead writers."""

import os
import subprocess

import pytest

from agents.experiments import run_directory
from agents.utils import checkpointing


def test_resume_without_a_checkpoint_is_an_error(tmp_path):
  with pytest.raises(ValueError, match='no checkpoint'):
    with run_directory.RunDirectory(str(tmp_path), resume=True):
      pass
  checkpointing.save({'counter': {'steps': 1}}, str(tmp_path / 'checkpoint.pt'))
  with pytest.raises(ValueError, match='pass --resume'):
    with run_directory.RunDirectory(str(tmp_path)):
      pass


def test_run_directory_refuses_a_workdir_that_cannot_be_made(tmp_path):
  (tmp_path / 'file').write_text('')
  with pytest.raises(ValueError, match='is a file, not a folder'):
    with run_directory.RunDirectory(str(tmp_path / 'file')):
      pass
  with pytest.raises(ValueError, match='Cannot create the workdir'):
    with run_directory.RunDirectory(str(tmp_path / 'file' / 'run')):
      pass


def test_run_start_removes_only_dead_writers_temporary_files(tmp_path):
  dead = subprocess.Popen(['true'])
  dead.wait()
  alive = subprocess.Popen(['sleep', '30'])
  try:
    (tmp_path / f'.tmp-{dead.pid}-aaaaaaaaaaaa.pt').write_bytes(b'x')
    (tmp_path / f'.tmp-{alive.pid}-bbbbbbbbbbbb.pt').write_bytes(b'x')
    (tmp_path / '.tmpabcdef.pt').write_bytes(b'x')  # Not ours: left alone.
    with run_directory.RunDirectory(str(tmp_path)):
      pass
    assert sorted(os.listdir(tmp_path)) == sorted(
        ['.lock', f'.tmp-{alive.pid}-bbbbbbbbbbbb.pt', '.tmpabcdef.pt'])
  finally:
    alive.kill()
    alive.wait()
