"""agents/run.py from the command line: bad flags, a smoke run, resume; and the faults a run meets,
injected for real (issues 9 and 18): signals, a second run, kill -9, a disk that fills, a workdir
that cannot be made.
"""

import csv
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from agents import policies
from agents.experiments import run_directory
from agents.utils import checkpointing
from tests import helpers
from tests.agents.helpers import pool_file  # pylint: disable=unused-import

_REPO = helpers.REPO
_RUN = os.path.join(_REPO, 'agents', 'run.py')
_EVALUATE = os.path.join(_REPO, 'agents', 'evaluate.py')
# Small and in-process, so each run costs seconds.
_TINY = ['--num_envs=2', '--num_workers=0', '--network=16,16']


def _python(*args, **kwargs):
  return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                        cwd=kwargs.pop('cwd', _REPO), timeout=kwargs.pop('timeout', 240), **kwargs)


@pytest.mark.parametrize('flag, expected', [
    ('--task=walk_sideways', 'walk_pos_x'),  # The message lists the valid tasks.
    ('--agent=dqn', 'ppo'),
    ('--network=64,x', '--network must be positive integers'),
    ('--num_steps=0', 'num_steps'),
    ('--noise_obs=-1', 'noise_obs'),
])
def test_run_rejects_bad_flags_in_one_line(flag, expected):
  result = _python(_RUN, flag)
  assert result.returncode != 0
  assert expected in result.stderr
  assert 'Traceback' not in result.stderr


def test_run_smoke_trains_saves_and_evaluates(tmp_path):
  workdir = str(tmp_path / 'run')
  result = _python(_RUN, '--task=walk_pos_x', '--num_steps=600', '--eval_episodes=1',
                   f'--workdir={workdir}', *_TINY)
  assert result.returncode == 0, result.stderr[-2000:]
  for name in ('checkpoint.pt', 'policy.pt', 'episodes.csv', 'learner.csv', 'eval.json'):
    assert os.path.exists(os.path.join(workdir, name)), name
  metrics = json.load(open(os.path.join(workdir, 'eval.json')))
  assert metrics['episodes'] == 1 and 0 <= metrics['fall_rate'] <= 1
  assert 'mean_speed' in result.stdout

  # A finished run's workdir is not overwritten without --resume.
  again = _python(_RUN, '--task=walk_pos_x', '--num_steps=600', f'--workdir={workdir}', *_TINY)
  assert again.returncode != 0 and '--resume' in again.stderr

  # evaluate.py reads the task from the policy file and writes its JSON.
  out = str(tmp_path / 'eval.json')
  result = _python(_EVALUATE, f'--policy={workdir}/policy.pt', '--episodes=1', f'--json={out}')
  assert result.returncode == 0, result.stderr[-2000:]
  assert json.load(open(out))['task'] == 'walk_pos_x'
  bad = _python(_EVALUATE, f'--policy={tmp_path}/missing.pt')
  assert bad.returncode != 0 and 'No checkpoint' in bad.stderr and 'Traceback' not in bad.stderr


def _learner_steps(path):
  header, *rows = open(path).read().splitlines()
  column = header.split(',').index('steps')
  return [int(row.split(',')[column]) for row in rows]


def test_resume_after_kill_9_loses_at_most_one_interval(tmp_path):
  workdir = str(tmp_path / 'run')
  checkpoint = os.path.join(workdir, 'checkpoint.pt')
  command = [sys.executable, _RUN, '--task=walk_pos_x', '--num_steps=1000000',
             '--checkpoint_interval=1', '--eval_episodes=0', f'--workdir={workdir}', *_TINY]
  process = subprocess.Popen(command, cwd=_REPO, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
  try:
    deadline = time.time() + 120
    # Wait for a checkpoint after at least two learner updates, then kill without warning.
    while time.time() < deadline:
      if os.path.exists(checkpoint):
        steps = checkpointing.load(checkpoint)['counter'].get('steps', 0)
        if steps >= 2 * 128 * 2:
          break
      time.sleep(0.5)
    else:
      pytest.fail('no checkpoint appeared')
    time.sleep(1.5)
    process.send_signal(signal.SIGKILL)
    killed_at = time.time()
    process.wait()
  finally:
    if process.poll() is None:
      process.kill()
  state = checkpointing.load(checkpoint)  # The kill never leaves a half-written checkpoint.
  saved_steps = state['counter']['steps']
  saved_updates = state['learner']['num_updates']
  assert saved_updates >= 2
  # At most one interval (1 s) was lost, plus the learner update it waits for.
  assert killed_at - state['time'] < 1 + 3, killed_at - state['time']
  learner_csv = os.path.join(workdir, 'learner.csv')
  assert max(_learner_steps(learner_csv)) > saved_steps  # Rows the resume must drop.

  target = saved_steps + 600
  result = _python(_RUN, '--task=walk_pos_x', f'--num_steps={target}', '--resume',
                   '--eval_episodes=0', f'--workdir={workdir}', *_TINY)
  assert result.returncode == 0, result.stderr[-2000:]
  resumed = checkpointing.load(checkpoint)
  assert resumed['counter']['steps'] >= target
  assert resumed['learner']['num_updates'] > saved_updates  # It continued, not restarted.
  assert f'resumed at step {saved_steps} (update {saved_updates})' in result.stdout
  # The counter continued: learner steps only increase, and the resumed run's first update is
  # one rollout (2 x 64 steps) past the checkpoint, not one from 0.
  steps = _learner_steps(learner_csv)
  assert steps == sorted(steps) and len(set(steps)) == len(steps)
  assert min(s for s in steps if s > saved_steps) <= saved_steps + 2 * 64
  assert resumed['updates'] - saved_updates <= 600 // 128 + 2  # ~600 steps, not `target`.
  # The step count continued from the checkpoint: far fewer than `target` new steps were run.
  episodes = open(os.path.join(workdir, 'episodes.csv')).read().splitlines()
  assert episodes[0].startswith('episode_return')  # One header, appended to across restarts.
  assert sum(line.startswith('episode_return') for line in episodes) == 1


def test_resume_rejects_a_different_run(tmp_path):
  workdir = str(tmp_path / 'run')
  first = _python(_RUN, '--task=walk_pos_x', '--num_steps=300', '--eval_episodes=0',
                  f'--workdir={workdir}', *_TINY)
  assert first.returncode == 0, first.stderr[-2000:]
  other = _python(_RUN, '--task=walk_neg_y', '--num_steps=600', '--resume', '--eval_episodes=0',
                  f'--workdir={workdir}', *_TINY)
  assert other.returncode != 0
  assert 'different run' in other.stderr and 'Traceback' not in other.stderr
  with open(os.path.join(workdir, 'checkpoint.pt'), 'r+b') as f:
    f.truncate(100)
  corrupt = _python(_RUN, '--task=walk_pos_x', '--num_steps=600', '--resume',
                    '--eval_episodes=0', f'--workdir={workdir}', *_TINY)
  assert corrupt.returncode != 0 and 'corrupt' in corrupt.stderr
  assert 'Traceback' not in corrupt.stderr


@pytest.mark.parametrize('flag, expected', [
    ('--learner=num_epochs', 'name=value'),
    ('--learner=epochs=3', "valid fields: ['anneal_learning_rate'"),
    ('--learner=num_epochs=many', 'num_epochs must be a int'),
])
def test_run_rejects_bad_learner_overrides(flag, expected, tmp_path):
  result = _python(_RUN, flag, '--num_steps=10', f'--workdir={tmp_path}', *_TINY)
  assert result.returncode != 0
  assert expected in result.stderr and 'Traceback' not in result.stderr


@pytest.mark.parametrize('args, expected', [
    (['--task=walk_pos_x', '--agent=selector'], 'runs on the tasks'),
    (['--task=goto', '--agent=selector', '--primitives=/nonexistent'], 'Missing primitive'),
    (['--task=goto', '--agent=block_alternate', '--learner=regression_target=median'],
     'regression_target must be one of'),
    (['--task=goto', '--agent=selector', '--act_every=0'], 'act_every'),
])
def test_generalising_agents_reject_bad_input_in_one_line(args, expected, tmp_path):
  result = _python(_RUN, *args, f'--workdir={tmp_path / "run"}', *_TINY)
  assert result.returncode != 0
  assert expected in result.stderr, result.stderr
  assert 'Traceback' not in result.stderr


def test_steer_agent_writes_a_controller_that_evaluate_runs(tmp_path, capsys):
  workdir = tmp_path / 'steer'
  result = _python(_RUN, '--task=goto', '--agent=steer', f'--workdir={workdir}',
                   '--eval_episodes=1')
  assert result.returncode == 0, result.stderr
  assert json.loads((workdir / 'eval.json').read_text())['episodes'] == 1
  assert result.stdout.count('evaluation (deterministic, 1 episodes):') == 1  # Not twice.
  # A Python call writes the same files, eval.json included, and prints the same lines.
  from agents import experiments  # pylint: disable=g-import-not-at-top
  called = tmp_path / 'python'
  experiments.train(experiments.TrainConfig(task='goto', agent='steer', workdir=str(called),
                                          eval_episodes=1))
  assert sorted(os.listdir(called)) == sorted(os.listdir(workdir))
  assert (called / 'eval.json').read_text() == (workdir / 'eval.json').read_text()
  assert (capsys.readouterr().out.replace(str(called), 'WORKDIR') ==
          result.stdout.replace(str(workdir), 'WORKDIR'))
  experiments.train(experiments.TrainConfig(task='goto', agent='steer', workdir=str(tmp_path / 'n'),
                                          eval_episodes=0), progress=False)
  assert not (tmp_path / 'n' / 'eval.json').exists()
  with pytest.raises(ValueError, match='--eval_episodes must be 0 or more'):
    experiments.train(experiments.TrainConfig(task='goto', agent='steer', eval_episodes=-1))


# ---------------------------------------------------------------------------------------------
# Signals, a second run, kill -9, resume and its logs (issue 9, items 1-3).

# Tiny, and long enough to last until it is stopped.
_LONG = ['--task=walk_pos_x', '--num_envs=2', '--network=16,16', '--eval_episodes=0',
         '--num_steps=1000000']


def _start(workdir, *flags):
  return subprocess.Popen([sys.executable, _RUN, f'--workdir={workdir}', *_LONG, *flags],
                          cwd=_REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _rows(path):
  with open(path, newline='') as f:
    return list(csv.DictReader(f))


def _wait_for(condition, process, what, timeout=90):
  deadline = time.time() + timeout
  while time.time() < deadline:
    if process.poll() is not None:
      pytest.fail(f'the run ended before {what}: {process.stderr.read()[-2000:]}')
    if condition():
      return
    time.sleep(0.1)
  pytest.fail(f'timed out waiting for {what}')


def _learner_rows(workdir):
  path = os.path.join(workdir, 'learner.csv')
  return _rows(path) if os.path.exists(path) else []


def _finish(process, timeout=60):
  try:
    out, err = process.communicate(timeout=timeout)
  finally:
    if process.poll() is None:
      process.kill()
  return process.returncode, out, err


def _steps(workdir, name):
  return [int(row['steps']) for row in _rows(os.path.join(workdir, name))]


def test_signals_save_a_second_run_is_refused_and_resume_continues(tmp_path):
  workdir = str(tmp_path / 'run')
  checkpoint = os.path.join(workdir, 'checkpoint.pt')

  # 1. SIGTERM saves the checkpoint, even with no periodic one yet, and ends in one line.
  first = _start(workdir, '--num_workers=1', '--checkpoint_interval=1000')
  try:
    _wait_for(lambda: len(_learner_rows(workdir)) >= 2, first, 'two learner updates')
    # 2. While it runs, a second run (this process) is refused, naming the holder's PID.
    with pytest.raises(ValueError, match=f'in use by a run in process {first.pid}'):
      with run_directory.RunDirectory(workdir, resume=True):
        pass
    assert not os.path.exists(checkpoint)  # Only the signal will write one.
    first.send_signal(signal.SIGTERM)
    code, _, err = _finish(first)
  finally:
    if first.poll() is None:
      first.kill()
  assert code == 128 + signal.SIGTERM, err[-2000:]
  assert 'interrupted (SIGTERM)' in err and '--resume' in err and 'Traceback' not in err
  state = checkpointing.load(checkpoint)
  saved_steps, saved_updates = state['counter']['steps'], state['updates']
  assert saved_updates >= 2 and saved_steps >= max(_steps(workdir, 'learner.csv'))
  assert len(state['random']['environments'][0]) == 2  # Read back from the worker.

  # 3. A resumed run says where it resumed. Killed with -9 after a periodic checkpoint, it
  # leaves rows past that checkpoint, and its lock (the kernel drops it).
  second = _start(workdir, '--num_workers=0', '--checkpoint_interval=1', '--resume')
  try:
    def rows_past_a_checkpoint():
      if not os.path.exists(checkpoint):
        return False
      steps = checkpointing.load(checkpoint)['counter']['steps']
      return steps > saved_steps and max(_steps(workdir, 'learner.csv')) > steps
    _wait_for(rows_past_a_checkpoint, second, 'rows past a periodic checkpoint')
    second.send_signal(signal.SIGKILL)
    _, out, _ = _finish(second)
  finally:
    if second.poll() is None:
      second.kill()
  assert f'resumed at step {saved_steps} (update {saved_updates})' in out
  killed = checkpointing.load(checkpoint)
  assert max(_steps(workdir, 'learner.csv')) > killed['counter']['steps']
  dead_writer = os.path.join(workdir, f'.tmp-{second.pid}-0123456789ab.pt')
  with open(dead_writer, 'wb') as f:
    f.write(b'half a checkpoint')  # What a kill -9 in mid-write leaves.

  # 4. The next resume is not blocked by the dead run's lock; it drops the rows past the
  # checkpoint and the dead writer's temporary file, and SIGHUP stops it as SIGTERM does.
  third = _start(workdir, '--num_workers=0', '--checkpoint_interval=1000', '--resume')
  try:
    _wait_for(lambda: max(_steps(workdir, 'learner.csv')) > killed['counter']['steps'] + 256,
              third, 'training past the checkpoint')
    third.send_signal(signal.SIGHUP)
    code, out, err = _finish(third)
  finally:
    if third.poll() is None:
      third.kill()
  assert code == 128 + signal.SIGHUP and 'interrupted (SIGHUP)' in err, err[-2000:]
  assert f'resumed at step {killed["counter"]["steps"]} (update {killed["updates"]})' in out
  assert not os.path.exists(dead_writer)
  for name in ('learner.csv', 'episodes.csv'):  # Steps only ever increase, across 3 runs.
    steps = _steps(workdir, name)
    assert steps == sorted(steps) and len(steps) > 2, name
  learner_steps = _steps(workdir, 'learner.csv')
  assert len(set(learner_steps)) == len(learner_steps)
  # Each resume continued the counter: no run started again from 0.
  assert min(learner_steps[len(learner_steps) // 2:]) > saved_steps
  wall = [float(row['wall_seconds']) for row in _rows(os.path.join(workdir, 'learner.csv'))]
  assert wall == sorted(wall)  # wall_seconds continues from the checkpoint.
  assert checkpointing.load(checkpoint)['updates'] > killed['updates']


# ---------------------------------------------------------------------------------------------
# A disk that fills, a workdir that cannot be made: one line (issue 18).

# Small and in-process; a checkpoint every second, so a run saves several within seconds.
_SMALL = ['--task=walk_pos_x', '--num_envs=2', '--num_workers=0', '--network=16,16',
          '--eval_episodes=0', '--checkpoint_interval=1']
_NO_SPACE = re.compile(
    r'error: No space left on device: writing (?P<file>\S+) needs (?P<needed>[\d,]+) bytes, and '
    r'(?P<free>[\d,]+) are left there\. The last checkpoint, (?P<checkpoint>\S+) '
    r'\(step (?P<steps>\d+)\), is intact: free some space, then add --resume to continue from '
    r'it\.')


def _error_lines(stderr):
  return [line for line in stderr.splitlines() if line.startswith('error:')]


def _temporaries(folder):
  return [name for name in os.listdir(folder) if name.startswith('.tmp-')]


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


# ---------------------------------------------------------------------------------------------
# Fine-tuning a primitive from a start-state pool (takeover).

ROOT = helpers.REPO
# The primitives of plain networks, each PPO on its own task: what --init_policy fine-tunes on
# that task (the committed ones are one network behind FixedHeading: agents/methods/takeover.py).
PLAIN_PRIMITIVES = os.path.join(helpers.PRETRAINED, 'before_takeover')


def test_run_fine_tunes_a_primitive_from_the_pool(tmp_path, pool_file):
  workdir = tmp_path / 'run'
  result = subprocess.run(
      [sys.executable, os.path.join(ROOT, 'agents', 'run.py'), '--task=walk_neg_x',
       f'--init_policy={os.path.join(PLAIN_PRIMITIVES, "walk_neg_x.pt")}',
       f'--start_states={pool_file[0]}', '--fall_cost=10', '--init_log_std=-1',
       '--num_steps=512', '--num_envs=4', '--num_workers=0',
       f'--workdir={workdir}', '--eval_episodes=0'], capture_output=True, text=True, cwd=ROOT,
      timeout=300)
  assert result.returncode == 0, result.stderr
  state = torch_load(workdir / 'checkpoint.pt')
  assert 'start_states' in state['run']['task_kwargs']
  assert json.loads(state['run']['task_kwargs'])['fall_cost'] == 10
  assert state['run']['init_log_std'] == -1
  assert state['run']['init_policy'] == policies.sha256(
      os.path.join(PLAIN_PRIMITIVES, 'walk_neg_x.pt'))
  for args, message in ((['--task=goto', '--start_states=x.npz'], 'for the walk tasks'),
                        (['--start_probability=0.3'], 'needs --start_states'),
                        (['--task=goto', '--fall_cost=5'], 'for the walk and joystick tasks'),
                        (['--task=walk', '--curriculum=warm_start'], 'for the joystick tasks'),
                        (['--task=goto', '--push_speed=1'], 'for the joystick tasks'),
                        (['--fall_cost=-5'], 'must be >= 0'),
                        (['--init_log_std=-1'], 'needs --init_policy'),
                        (['--agent=sac', f'--init_policy={pool_file[0]}'], 'is for the agents')):
    refused = subprocess.run([sys.executable, os.path.join(ROOT, 'agents', 'run.py'), *args,
                              f'--workdir={tmp_path / "refused"}'], capture_output=True,
                             text=True, cwd=ROOT, timeout=120)
    assert refused.returncode != 0 and message in refused.stderr, refused.stderr
    assert 'Traceback' not in refused.stderr



def test_run_trains_with_a_drift_margin_and_refuses_one_off_the_walk_tasks(tmp_path):
  workdir = tmp_path / 'run'
  result = subprocess.run(
      [sys.executable, os.path.join(ROOT, 'agents', 'run.py'), '--task=walk_pos_x',
       '--drift_margin=0.5', '--num_steps=256', '--num_envs=4', '--num_workers=0',
       '--network=16,16', f'--workdir={workdir}', '--eval_episodes=0'],
      capture_output=True, text=True, cwd=ROOT, timeout=300)
  assert result.returncode == 0, result.stderr
  state = torch_load(workdir / 'checkpoint.pt')
  assert json.loads(state['run']['task_kwargs'])['drift_margin'] == 0.5
  for args, message in ((['--task=goto', '--drift_margin=0.5'], 'for the walk tasks'),
                        (['--drift_margin=0'], 'drift_margin must be a positive speed')):
    refused = subprocess.run([sys.executable, os.path.join(ROOT, 'agents', 'run.py'), *args,
                              f'--workdir={tmp_path / "refused"}'], capture_output=True,
                             text=True, cwd=ROOT, timeout=120)
    assert refused.returncode != 0 and message in refused.stderr, refused.stderr
    assert 'Traceback' not in refused.stderr

def test_run_trains_on_rough_ground_and_refuses_it_off_the_locogen_tasks(tmp_path):
  def train(workdir, *args):
    return subprocess.run(
        [sys.executable, os.path.join(ROOT, 'agents', 'run.py'), '--task=walk_rough', *args,
         '--num_steps=256', '--num_envs=4', '--num_workers=0', f'--workdir={workdir}',
         '--eval_episodes=0'], capture_output=True, text=True, cwd=ROOT, timeout=300)

  result = train(tmp_path / 'run', '--roughness=0.3', '--min_roughness=0.1', '--network=16,16')
  assert result.returncode == 0, result.stderr
  kwargs = json.loads(torch_load(tmp_path / 'run' / 'checkpoint.pt')['run']['task_kwargs'])
  assert (kwargs['roughness'], kwargs['min_roughness']) == (0.3, 0.1)
  # The takeover walker, warm-started onto ground it sees: its first layer is widened.
  result = train(tmp_path / 'seeing', '--agent=takeover', '--height_scan',
                 '--init_policy=walk_takeover')
  assert result.returncode == 0, result.stderr
  from agents import policies  # pylint: disable=g-import-not-at-top
  network = policies.network_of(policies.load_policy(str(tmp_path / 'seeing' / 'policy.pt')))
  assert network.config.obs_keys[-1] == 'height_scan'
  for args, message in ((['--roughness=-1'], 'roughness'),
                        (['--roughness=0.2', '--min_roughness=0.3'], 'min_roughness must be at most')):
    refused = subprocess.run([sys.executable, os.path.join(ROOT, 'agents', 'run.py'), *args,
                              f'--workdir={tmp_path / "refused"}'], capture_output=True,
                             text=True, cwd=ROOT, timeout=120)
    assert refused.returncode != 0 and message in refused.stderr, refused.stderr
    assert 'Traceback' not in refused.stderr


def torch_load(path):
  from agents.utils import checkpointing  # pylint: disable=g-import-not-at-top
  return checkpointing.load(str(path))


# ---------------------------------------------------------------------------------------------
# Ray actors.

def test_run_py_refuses_num_workers_with_ray():
  result = subprocess.run(
      [sys.executable, os.path.join(_REPO, 'agents', 'run.py'), '--actors=ray',
       '--num_workers=1'], cwd=_REPO, capture_output=True, text=True, timeout=120, check=False)
  assert result.returncode == 1
  assert result.stderr.strip().splitlines()[-1] == (
      'error: --num_workers is for --actors=local; Ray runs take --num_actors.')
