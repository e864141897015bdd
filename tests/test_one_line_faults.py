"""Faults that end in one line (issue 18): a full disk, a workdir that cannot be made, and a planner
given a task that is not locogen's.

On the code before issue 18 the first two ended in a traceback and the planner accepted the task,
so each test here failed there.
"""

import errno
import os
import re
import shutil
import subprocess
import sys
import textwrap

from dm_control import suite
import pytest

import agents
import locogen_suite
from agents.utils import checkpointing
from agents.utils import files
from agents.experiments import run_directory

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_RUN = os.path.join(_REPO, 'agents', 'run.py')
# Small and in-process; a checkpoint every second, so a run saves several within seconds.
_SMALL = ['--task=walk_pos_x', '--num_envs=2', '--num_workers=0', '--network=16,16',
          '--eval_episodes=0', '--checkpoint_interval=1']
_NO_SPACE = re.compile(
    r'error: No space left on device: writing (?P<file>\S+) needs (?P<needed>[\d,]+) bytes, and '
    r'(?P<free>[\d,]+) are left there\. The last checkpoint, (?P<checkpoint>\S+) '
    r'\(step (?P<steps>\d+)\), is intact: free some space, then add --resume to continue from '
    r'it\.')


def _python(*args, cwd=_REPO, timeout=240):
  return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd,
                        timeout=timeout)


def _error_lines(stderr):
  return [line for line in stderr.splitlines() if line.startswith('error:')]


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


# run.py with agents.files' writes failing once the first checkpoint is written, as a disk that
# fills during a run: the policy file written next finds no room (and so does the checkpoint that
# the run then tries to save), whether that checkpoint came on the way or at the end.
_FILLS_AFTER_FIRST_SAVE = textwrap.dedent('''
    import errno, os, runpy, sys
    sys.path.insert(0, {repo!r})
    from agents.utils import files
    saved = []

    class Full:
      def __init__(self, f):
        self._f = f
      def write(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
      def fileno(self):
        return self._f.fileno()
      def __enter__(self):
        return self
      def __exit__(self, *exc_info):
        self._f.close()

    def filling_open(path, mode='r', *args, **kwargs):
      f = open(path, mode, *args, **kwargs)
      if 'w' in mode and path.endswith('.pt'):
        saved.append(path)
        if len(saved) > 1:  # The first checkpoint.pt fits.
          return Full(f)
      return f

    files.open = filling_open
    sys.argv = [{run!r}] + sys.argv[1:]
    runpy.run_path({run!r}, run_name='__main__')
''')


def test_run_on_a_disk_that_fills_ends_in_one_line_and_resumes(tmp_path):
  workdir = str(tmp_path / 'run')
  full = _python('-c', _FILLS_AFTER_FIRST_SAVE.format(repo=_REPO, run=_RUN),
                 f'--workdir={workdir}', *_SMALL, '--num_steps=600')
  assert full.returncode == 1, full.stderr[-3000:]
  assert 'Traceback' not in full.stderr, full.stderr[-3000:]
  lines = _error_lines(full.stderr)
  assert len(lines) == 1, full.stderr[-3000:]
  match = _NO_SPACE.fullmatch(lines[0])
  assert match, lines[0]
  checkpoint = os.path.join(workdir, run_directory.CHECKPOINT)
  assert match['checkpoint'] == checkpoint
  assert match['file'] in (checkpoint, os.path.join(workdir, run_directory.POLICY))
  state = checkpointing.load(checkpoint)  # Intact: its hash checks.
  assert state['counter']['steps'] == int(match['steps']) > 0
  assert not _temporaries(workdir)

  # Space is freed: --resume continues from that checkpoint (for a step past it).
  steps = int(match['steps'])
  resumed = _python(_RUN, f'--workdir={workdir}', '--resume', *_SMALL, f'--num_steps={steps + 1}')
  assert resumed.returncode == 0, resumed.stderr[-3000:]
  assert f'resumed at step {steps} ' in resumed.stdout
  assert checkpointing.load(checkpoint)['counter']['steps'] > steps


def _can_mount_a_tmpfs(folder):
  if shutil.which('unshare') is None:
    return False
  probe = subprocess.run(['unshare', '--mount', 'mount', '-t', 'tmpfs', '-o', 'size=64k', 'tmpfs',
                          str(folder)], capture_output=True)
  return probe.returncode == 0


# A real full disk, in a mount namespace of its own (so nothing outside sees the mount): a tmpfs
# that is filled once the first checkpoint is on it; then the filler goes and the run resumes.
_REAL_DISK = textwrap.dedent('''
    set -u
    mount -t tmpfs -o size=4m tmpfs "$DISK"
    timeout 300 "$PYTHON" "$RUN" --workdir="$DISK/run" "$@" --num_steps=1000000 \
        > "$OUT/full.out" 2> "$OUT/full.err" &
    run=$!
    for _ in $(seq 1200); do [ -e "$DISK/run/checkpoint.pt" ] && break; sleep 0.1; done
    dd if=/dev/zero of="$DISK/filler" bs=4k 2> /dev/null
    wait $run
    echo $? > "$OUT/full.rc"
    cp -a "$DISK/run" "$OUT/after"
    rm "$DISK/filler"
    steps=$(grep -o '(step [0-9]*)' "$OUT/full.err" | tr -dc 0-9)
    "$PYTHON" "$RUN" --workdir="$DISK/run" --resume "$@" --num_steps=$((${steps:-0} + 1)) \
        > "$OUT/resumed.out" 2> "$OUT/resumed.err"
    echo $? > "$OUT/resumed.rc"
''')


@pytest.mark.slow
def test_run_on_a_real_full_disk_ends_in_one_line_and_resumes(tmp_path):
  disk = tmp_path / 'disk'
  disk.mkdir()
  if not _can_mount_a_tmpfs(disk):
    pytest.skip('needs `unshare --mount` and the right to mount a tmpfs (root)')
  environment = dict(os.environ, DISK=str(disk), OUT=str(tmp_path), PYTHON=sys.executable,
                     RUN=_RUN)
  subprocess.run(['unshare', '--mount', 'bash', '-c', _REAL_DISK, 'disk', *_SMALL],
                 env=environment, cwd=_REPO, timeout=400, check=True)
  stderr = (tmp_path / 'full.err').read_text()
  assert (tmp_path / 'full.rc').read_text().strip() == '1', stderr[-3000:]
  assert 'Traceback' not in stderr, stderr[-3000:]
  lines = _error_lines(stderr)
  assert len(lines) == 1, stderr[-3000:]
  match = _NO_SPACE.fullmatch(lines[0])
  assert match, lines[0]
  assert os.path.basename(match['file']) in (run_directory.CHECKPOINT, run_directory.POLICY)
  after = str(tmp_path / 'after')
  assert checkpointing.load(os.path.join(after, run_directory.CHECKPOINT))['counter'][
      'steps'] == int(match['steps']) > 0
  assert not _temporaries(after)
  resumed = (tmp_path / 'resumed.out').read_text()
  assert (tmp_path / 'resumed.rc').read_text().strip() == '0', (
      tmp_path / 'resumed.err').read_text()[-3000:]
  assert f'resumed at step {match["steps"]} ' in resumed


@pytest.mark.parametrize('workdir', ['/proc/nope', 'FILE/run'])
def test_a_workdir_that_cannot_be_made_is_one_line_before_anything_starts(workdir, tmp_path):
  if workdir.startswith('/proc') and not os.path.isdir('/proc'):
    pytest.skip('no /proc here')
  (tmp_path / 'FILE').write_text('a file, not a folder')
  workdir = workdir.replace('FILE', str(tmp_path / 'FILE'))
  result = _python(_RUN, f'--workdir={workdir}', *_SMALL)
  assert result.returncode == 1
  assert 'Traceback' not in result.stderr, result.stderr[-3000:]
  assert _error_lines(result.stderr) == [result.stderr.strip().splitlines()[-1]]
  assert workdir in result.stderr and '--workdir' in result.stderr
  assert 'steps' not in result.stderr + result.stdout  # No progress bar: nothing started.
  assert (tmp_path / 'FILE').read_text() == 'a file, not a folder'


def test_run_directory_refuses_a_workdir_that_cannot_be_made(tmp_path):
  (tmp_path / 'file').write_text('')
  with pytest.raises(ValueError, match='is a file, not a folder'):
    with run_directory.RunDirectory(str(tmp_path / 'file')):
      pass
  with pytest.raises(ValueError, match='Cannot create the workdir'):
    with run_directory.RunDirectory(str(tmp_path / 'file' / 'run')):
      pass


def test_the_planner_refuses_an_environment_that_is_not_a_locogen_task():
  with pytest.raises(ValueError, match=r'locogen task.*rollout_reward.*cartpole\.Balance'):
    agents.mpc_policy(suite.load('cartpole', 'swingup', task_kwargs={'random': 0}))
  with pytest.raises(ValueError, match='dm_control environment'):
    agents.mpc_policy(object())
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  with agents.mpc_policy(env, num_samples=8, nthread=0) as policy:  # A locogen task still plans.
    assert policy(env.reset()).shape == (8,)
