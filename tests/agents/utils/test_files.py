"""agents/utils/files.py: atomic writes, and a full disk that leaves the last file whole and
says in one line what the write needed (issues 9 and 18)."""

import errno
import os
import re
import stat

import pytest
import torch

from agents.utils import checkpointing
from agents.utils import files


def test_a_failure_between_write_and_rename_leaves_the_old_file_whole(tmp_path, monkeypatch):
  path = str(tmp_path / 'checkpoint.pt')
  checkpointing.save({'counter': {'steps': 1}, 'weights': torch.arange(1000.0)}, path)
  before = open(path, 'rb').read()

  def failing_replace(*unused):
    raise OSError(28, 'No space left on device')
  monkeypatch.setattr(files.os, 'replace', failing_replace)
  with pytest.raises(OSError, match='No space'):
    checkpointing.save({'counter': {'steps': 2}, 'weights': torch.zeros(1000)}, path)
  monkeypatch.undo()
  assert open(path, 'rb').read() == before
  assert checkpointing.load(path)['counter'] == {'steps': 1}
  assert os.listdir(tmp_path) == ['checkpoint.pt']  # No temporary file left.


def test_atomic_writes_keep_the_umask_alone_and_sync_the_folder(tmp_path, monkeypatch):
  mask = os.umask(0o027)
  try:
    events = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(files.os, 'umask', lambda *a: pytest.fail('os.umask was called'))
    monkeypatch.setattr(files.os, 'fsync', lambda fd: events.append(
        'fsync folder' if stat.S_ISDIR(os.fstat(fd).st_mode) else 'fsync file') or real_fsync(fd))
    monkeypatch.setattr(files.os, 'replace',
                        lambda *a: events.append('rename') or real_replace(*a))
    files.write_text(str(tmp_path / 'a.json'), '{}')
  finally:
    monkeypatch.undo()
    os.umask(mask)
  assert events == ['fsync file', 'rename', 'fsync folder']
  assert stat.S_IMODE(os.stat(tmp_path / 'a.json').st_mode) == 0o640  # 0o666 less the umask.


# ---------------------------------------------------------------------------------------------
# A full disk (issue 18).

def _temporaries(folder):
  return [name for name in os.listdir(folder) if name.startswith('.tmp-')]


class _FullFile:
  """A file whose disk fills after `left[0]` more bytes: the rest of a write raises ENOSPC."""

  def __init__(self, f, left):
    self._f, self._left = f, left

  def write(self, data):
    if len(data) > self._left[0]:
      self._f.write(data[:self._left[0]])  # A disk takes what fits, then refuses.
      self._left[0] = 0
      raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    self._left[0] -= len(data)
    return self._f.write(data)

  def fileno(self):
    return self._f.fileno()

  def __enter__(self):
    return self

  def __exit__(self, *exc_info):
    self._f.close()


@pytest.fixture
def full_disk(monkeypatch):
  """Makes agents.files' writes find `room[0]` bytes of disk, then ENOSPC; returns `room`."""
  room = [0]
  monkeypatch.setattr(files, 'open', lambda *args, **kwargs: _FullFile(open(*args, **kwargs), room),
                      raising=False)
  return room


@pytest.mark.parametrize('write, content', [(files.write_bytes, b'x' * 1000),
                                            (files.write_text, 'y' * 1000)])
def test_a_full_disk_leaves_the_file_and_says_what_it_needed(write, content, full_disk, tmp_path):
  path = str(tmp_path / 'state.bin')
  with open(path, 'wb') as f:
    f.write(b'the last good one')
  full_disk[0] = 600  # Room for part of the write only.
  with pytest.raises(files.NoSpaceError) as raised:
    write(path, content)
  message = str(raised.value)
  assert '\n' not in message and path in message, message
  assert re.fullmatch(r'No space left on device: writing \S+ needs 1,000 bytes, and [\d,]+ are '
                      r'left there\.', message), message
  assert raised.value.errno == errno.ENOSPC and raised.value.needed == 1000
  assert isinstance(raised.value, OSError)  # Callers that catch OSError still do.
  with open(path, 'rb') as f:
    assert f.read() == b'the last good one'
  assert not _temporaries(tmp_path)


def test_a_full_disk_keeps_the_last_checkpoint(full_disk, tmp_path):
  path = str(tmp_path / 'checkpoint.pt')
  full_disk[0] = 10**9
  checkpointing.save({'counter': {'steps': 1}}, path)
  full_disk[0] = 100
  with pytest.raises(files.NoSpaceError, match='checkpoint.pt needs'):
    checkpointing.save({'counter': {'steps': 2}}, path)
  assert checkpointing.load(path) == {'counter': {'steps': 1}}
  assert not _temporaries(tmp_path)


def test_other_write_errors_pass_through(monkeypatch, tmp_path):
  def refuse(*unused_args, **unused_kwargs):
    raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))
  monkeypatch.setattr(files, 'open', refuse, raising=False)
  with pytest.raises(PermissionError):
    files.write_bytes(str(tmp_path / 'a.bin'), b'x')
