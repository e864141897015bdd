"""Faults injected for real (issue 9): signals, a second run, kills, corrupt files, dying workers.

Each test provokes one fault the way it happens in use (a signal from outside, a kill -9, a
flipped bit, a worker killed by PID) and checks what the user then sees.
"""

import csv
import functools
import hashlib
import io
import math
import os
import signal
import stat
import subprocess
import sys
import time
import warnings

import dm_env
import numpy as np
import pytest
import torch

import locogen_suite
from agents.utils import checkpointing
from agents import environment_loop
from agents import experiments
from agents.utils import files
from agents.utils import loggers
from agents import networks
from agents import policies
from agents.policies import primitives
from agents.experiments import run_directory
from agents.envs import vector_env
from agents.methods import selector
from agents.methods import steer
from tests import fake_envs

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_RUN = os.path.join(_REPO, 'agents', 'run.py')
_TINY = ['--task=walk_pos_x', '--num_envs=2', '--network=16,16', '--eval_episodes=0',
         '--num_steps=1000000']


# ---------------------------------------------------------------------------------------------
# Items 1-3: signals, a second run, kill -9, resume and its logs (real processes).

def _start(workdir, *flags):
  return subprocess.Popen([sys.executable, _RUN, f'--workdir={workdir}', *_TINY, *flags],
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


def test_resume_without_a_checkpoint_is_an_error(tmp_path):
  with pytest.raises(ValueError, match='no checkpoint'):
    with run_directory.RunDirectory(str(tmp_path), resume=True):
      pass
  checkpointing.save({'counter': {'steps': 1}}, str(tmp_path / 'checkpoint.pt'))
  with pytest.raises(ValueError, match='pass --resume'):
    with run_directory.RunDirectory(str(tmp_path)):
      pass


def test_resume_drops_log_rows_past_the_checkpoint_and_a_torn_line(tmp_path):
  path = str(tmp_path / 'episodes.csv')
  with open(path, 'w') as f:
    f.write('episode_return,steps\n1.0,100\n2.0,200\n3.0,300\n4.0,40')  # Torn last line.
  assert loggers.trim_csv(path, 200) == 2
  assert [row['steps'] for row in _rows(path)] == ['100', '200']
  assert loggers.trim_csv(path, None) == 2 and not os.path.exists(path)  # A fresh start.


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


# ---------------------------------------------------------------------------------------------
# Item 4: random states in the checkpoint; a resumed run against an uninterrupted one.

def _block_alternate(workdir, resume=False):
  return experiments.TrainConfig(
      task='goto', agent='block_alternate', num_envs=2, num_workers=0, workdir=workdir,
      resume=resume, eval_episodes=0, learner_overrides={
          'num_cycles': 1, 'rl_steps': 128, 'samples_per_primitive': 16,
          'regression_epochs': 2, 'regression_batch_size': 32, 'general_hidden': '16x16'})


def _same(a, b):
  """Whether two checkpoint values are equal bit for bit."""
  return checkpointing.content_hash(a) == checkpointing.content_hash(b)


def test_block_alternate_resumed_is_the_uninterrupted_run_bit_for_bit(tmp_path, monkeypatch,
                                                                      capsys):
  whole = str(tmp_path / 'whole')
  # The general policy starts from torch's ambient state, as in a fresh process: make it equal.
  torch.manual_seed(0)
  experiments.train(_block_alternate(whole), progress=False)

  # Interrupted (as by Ctrl-C) when the sixth phase starts, after five phases were saved.
  cut = str(tmp_path / 'cut')
  run = environment_loop.EnvironmentLoop.run
  calls = []

  def interrupted(self, *args, **kwargs):
    calls.append(1)
    if len(calls) == 6:
      raise KeyboardInterrupt
    return run(self, *args, **kwargs)
  monkeypatch.setattr(environment_loop.EnvironmentLoop, 'run', interrupted)
  torch.manual_seed(0)
  with pytest.raises(KeyboardInterrupt):
    experiments.train(_block_alternate(cut), progress=False)
  monkeypatch.setattr(environment_loop.EnvironmentLoop, 'run', run)
  saved = checkpointing.load(os.path.join(cut, 'checkpoint.pt'))
  assert saved['phases_done'] == 5 and saved['updates'] == 1
  capsys.readouterr()
  torch.manual_seed(123)  # Whatever the state at the start, the checkpoint's is continued.
  experiments.train(_block_alternate(cut, resume=True), progress=False)
  assert f'resumed at step {saved["counter"]["steps"]} (update 1)' in capsys.readouterr().out

  a = checkpointing.load(os.path.join(whole, 'checkpoint.pt'))
  b = checkpointing.load(os.path.join(cut, 'checkpoint.pt'))
  assert a['counter'] == b['counter'] and a['updates'] == b['updates'] == 4
  for key in ('general', 'learners', 'random', 'phases_done'):
    assert _same(a[key], b[key]), key
  assert _rows(os.path.join(whole, 'block_alternate.csv')) == _rows(
      os.path.join(cut, 'block_alternate.csv'))


def test_a_resumed_run_continues_the_random_streams(tmp_path, monkeypatch):
  # Environments and torch are reseeded from --seed on every start; a resumed run must not
  # replay the first episodes and samples.
  starts, torch_states = [], []
  reset = vector_env.BatchedEnvironment.reset
  monkeypatch.setattr(vector_env.BatchedEnvironment, 'reset',
                      lambda self: starts.append(reset(self)) or starts[-1])
  sample = networks.GaussianPolicy.sample
  monkeypatch.setattr(networks.GaussianPolicy, 'sample',
                      lambda self, obs: torch_states.append(torch.get_rng_state()) or
                      sample(self, obs))
  workdir = str(tmp_path / 'run')
  config = experiments.TrainConfig(task='walk_pos_x', num_envs=2, num_workers=0, num_steps=300,
                                  hidden=(16, 16), workdir=workdir, eval_episodes=0)
  experiments.train(config, progress=False)
  first_start, first_torch = starts[0].observation['joint_angles'], torch_states[0]
  starts.clear(), torch_states.clear()
  saved = checkpointing.load(os.path.join(workdir, 'checkpoint.pt'))['random']
  experiments.train(experiments.TrainConfig(**dict(vars(config), resume=True, num_steps=600)),
                   progress=False)
  resumed_start = starts[0].observation['joint_angles']
  assert not np.array_equal(resumed_start, first_start)
  # torch continues from the saved state, not from --seed.
  assert torch.equal(torch_states[0], saved['torch'])
  assert not torch.equal(torch_states[0], first_torch)
  # Environment 0 continues its saved stream: a fresh one set to it draws the same start.
  env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 0})
  stream = saved['environments'][0][0]
  env.task.random.set_state(('MT19937', stream['keys'].numpy().astype(np.uint32),
                             stream['position'], stream['has_gauss'], stream['cached_gaussian']))
  np.testing.assert_array_equal(env.reset().observation['joint_angles'], resumed_start[0])


# ---------------------------------------------------------------------------------------------
# Items 5-7: corrupt files, unvalidated fields, references that leave their folder.

@pytest.fixture(name='ant_spec', scope='module')
def _ant_spec():
  return locogen_suite.load('locogen_ant', 'walk_pos_x').observation_spec()


def _ant_policy(spec, seed=0, keys=None):
  keys = keys or tuple(k for k in spec if k != 'command')
  torch.manual_seed(seed)
  policy = networks.GaussianPolicy(networks.NetworkConfig(
      keys, networks.observation_size(spec, keys), 8, hidden=(16, 16)))
  with torch.no_grad():
    for p in policy.parameters():
      p.normal_(0, 0.5)
  return policy


def _observations(spec, n=4):
  random = np.random.RandomState(0)
  return [{k: random.randn(*s.shape) for k, s in spec.items()} for _ in range(n)]


def _actions(policy, observations):
  return np.stack([policy(dm_env.restart(o)) for o in observations])


def _one_line_error(path, load=policies.load_policy):
  with pytest.raises(checkpointing.CheckpointError) as error:
    load(path)
  assert '\n' not in str(error.value)
  return str(error.value)


def test_flipped_bits_and_zeroed_runs_never_load_with_changed_actions(tmp_path, ant_spec):
  path = str(tmp_path / 'policy.pt')
  policies.save_policy(path, _ant_policy(ant_spec), {'task': 'walk_pos_x'})
  original = open(path, 'rb').read()
  observations = _observations(ant_spec)
  expected = _actions(policies.load_policy(path), observations)
  random = np.random.RandomState(0)
  loaded = 0
  with warnings.catch_warnings():
    warnings.simplefilter('error')  # Damage never passes for an old file without a hash.
    for trial in range(300):
      data = bytearray(original)
      position = random.randint(len(data))
      if trial % 2:
        data[position] ^= 1 << random.randint(8)
      else:
        data[position:position + 16] = bytes(len(data[position:position + 16]))
      with open(path, 'wb') as f:
        f.write(bytes(data))
      try:
        policy = policies.load_policy(path)
      except checkpointing.CheckpointError as error:
        assert '\n' not in str(error)
        continue
      loaded += 1  # Only where the damage missed the content (zip bookkeeping torch ignores).
      np.testing.assert_array_equal(_actions(policy, observations), expected)
  assert loaded < 150


def test_empty_text_truncated_and_tampered_files_give_one_line(tmp_path, ant_spec):
  path = str(tmp_path / 'policy.pt')
  policies.save_policy(path, _ant_policy(ant_spec), {'task': 'walk_pos_x'})
  data = open(path, 'rb').read()
  for content, reason in [(b'', 'empty'), (b'{"not": "a policy"}\n', 'not a locogen'),
                          (data[:len(data) // 2], 'corrupt')]:
    with open(path, 'wb') as f:
      f.write(content)
    assert reason in _one_line_error(path)
    assert reason in _one_line_error(path, checkpointing.load)
  # Weights changed by hand, the file otherwise valid: the stored hash no longer matches.
  state = torch.load(io.BytesIO(data), weights_only=True)
  state['state_dict']['log_std'] += 1.0
  torch.save(state, path)
  assert 'does not match the SHA-256' in _one_line_error(path)


def test_files_without_a_hash_load_with_one_warning(tmp_path, ant_spec):
  path = str(tmp_path / 'old.pt')
  policy = _ant_policy(ant_spec)
  torch.save({'format': policies.FORMAT, 'version': policies.VERSION, 'kind': 'gaussian',
              'network_config': policy.config.to_dict(), 'state_dict': policy.state_dict(),
              'metadata': {}}, path)
  with pytest.warns(UserWarning, match='no content SHA-256'):
    old = policies.load_policy(path)
  with warnings.catch_warnings():
    warnings.simplefilter('error')
    policies.load_policy(path)  # Once per file.
  observations = _observations(ant_spec)
  np.testing.assert_array_equal(_actions(old, observations),
                                _actions(policies.PolicyFunction(policy, {}), observations))


@pytest.mark.parametrize('folder', ['pretrained', os.path.join('pretrained', 'before_takeover')])
def test_pretrained_files_carry_hashes_and_their_references_match(folder):
  folder = os.path.join(_REPO, 'agents', folder)
  names = sorted(n for n in os.listdir(folder) if n.endswith('.pt'))
  assert len(names) >= 6
  referencing = 0
  with warnings.catch_warnings():
    warnings.simplefilter('error')  # No "no content SHA-256" warning.
    for name in names:
      path = os.path.join(folder, name)
      assert checkpointing.HASH_KEY in torch.load(path, weights_only=True), name
      policies.load_policy(path)
      state = checkpointing.load(path)
      for reference in state.get('primitives', ()):
        assert reference['sha256'] == policies.sha256(os.path.join(folder, reference['path']))
      referencing += 'primitives' in state
  assert referencing >= 1  # A steer or selector file, whose primitives lie beside it.


@pytest.fixture(name='primitive_folder')
def _primitive_folder(tmp_path, ant_spec):
  folder = tmp_path / 'controllers'
  for i, task in enumerate(primitives.PRIMITIVE_TASKS):
    policies.save_policy(str(folder / f'{task}.pt'), _ant_policy(ant_spec, i), {'task': task})
  return folder


def _selector_state(primitive_folder, ant_spec):
  path = str(primitive_folder / 'selector.pt')
  keys = ('joint_angles', 'command')
  network = networks.NetworkConfig(keys, networks.observation_size(ant_spec, keys), 2, (8,))
  paths = policies.primitive_paths(str(primitive_folder), primitives.PRIMITIVE_TASKS)
  selector.save(path, selector.HybridPolicy(network, num_choices=5), paths, act_every=2)
  steer.save(str(primitive_folder / 'steer.pt'), paths, goal_radius=0.5)
  return path, checkpointing.load(path)


def _broken(path, state, **changes):
  state = dict(state, **changes)
  for key in [k for k, v in changes.items() if v is _DROP]:
    del state[key]
  checkpointing.save(state, path)
  return _one_line_error(path)


_DROP = object()


def test_every_loaded_field_is_checked_and_named(primitive_folder, ant_spec, tmp_path):
  path, state = _selector_state(primitive_folder, ant_spec)
  policies.load_policy(path)  # Valid as written.
  broken = str(primitive_folder / 'broken.pt')
  assert 'metadata' in _broken(broken, state, metadata=['a', 'list'])
  assert 'metadata' in _broken(broken, state, metadata=None)
  assert 'act_every' in _broken(broken, state, act_every=_DROP)
  assert 'act_every' in _broken(broken, state, act_every=0)
  assert 'act_every' in _broken(broken, state, act_every=1.5)
  assert 'network_config.num_choices' in _broken(
      broken, state, network_config=dict(state['network_config'], num_choices=1))
  assert 'network_config.obs_dim' in _broken(
      broken, state, network_config=dict(state['network_config'], obs_dim=-3))
  assert 'primitives[1].sha256' in _broken(
      broken, state, primitives=[state['primitives'][0], {'task': 'walk_neg_x', 'path': 'x.pt'}])
  # A selector that references a steer file (a controller, not a primitive).
  steer_reference = dict(state['primitives'][0], path='steer.pt',
                         sha256=policies.sha256(str(primitive_folder / 'steer.pt')))
  assert 'primitives[0]' in _broken(broken, state,
                                    primitives=[steer_reference] + state['primitives'][1:])

  steer_state = checkpointing.load(str(primitive_folder / 'steer.pt'))
  assert 'goal_radius' in _broken(broken, steer_state, goal_radius=_DROP)
  assert 'goal_radius' in _broken(broken, steer_state, goal_radius=float('nan'))
  assert 'goal_radius' in _broken(broken, steer_state, goal_radius='half a metre')

  gaussian = str(tmp_path / 'direction.pt')
  policies.save_policy(gaussian, _ant_policy(ant_spec), stop_at_goal=0.5)
  direction = checkpointing.load(gaussian)
  for radius in (float('nan'), -1.0, 'far'):
    assert 'metadata.stop_radius' in _broken(
        gaussian, direction, metadata=dict(direction['metadata'], stop_radius=radius))
  assert 'metadata.stop_radius' in _broken(gaussian, direction, metadata={'command': 'direction'})
  assert 'state_dict' in _broken(gaussian, direction, state_dict=_DROP)


def test_references_stay_in_their_folder_and_are_read_once(primitive_folder, ant_spec, tmp_path,
                                                            monkeypatch):
  path, state = _selector_state(primitive_folder, ant_spec)
  broken = str(primitive_folder / 'broken.pt')
  outside = tmp_path / 'outside.pt'
  outside.write_bytes((primitive_folder / 'walk_pos_x.pt').read_bytes())
  digest = policies.sha256(str(outside))
  os.symlink(str(outside), str(primitive_folder / 'link.pt'))
  for reference in (str(outside), '../outside.pt', '../../../../../../etc/passwd', 'link.pt'):
    primitive = dict(state['primitives'][0], path=reference, sha256=digest)
    message = _broken(broken, state, primitives=[primitive] + state['primitives'][1:])
    assert 'outside its folder, refused' in message, message

  # Hashed and loaded from one read: a file swapped after the check cannot be the one used.
  opened = []
  real_open = open

  def counting_open(file, *args, **kwargs):
    opened.append(os.path.basename(str(file)))
    return real_open(file, *args, **kwargs)
  monkeypatch.setattr('builtins.open', counting_open)
  policies.load_policy(path)
  monkeypatch.undo()
  assert sorted(opened) == sorted(['selector.pt'] +
                                  [f'{task}.pt' for task in primitives.PRIMITIVE_TASKS])


def test_saving_a_selector_copies_primitives_from_elsewhere_beside_it(primitive_folder, ant_spec,
                                                                      tmp_path):
  paths = policies.primitive_paths(str(primitive_folder), primitives.PRIMITIVE_TASKS)
  path = str(tmp_path / 'run' / 'steer.pt')
  steer.save(path, paths, goal_radius=0.5)
  references = checkpointing.load(path)['primitives']
  assert [r['path'] for r in references] == [f'{t}.pt' for t in primitives.PRIMITIVE_TASKS]
  for task in primitives.PRIMITIVE_TASKS:
    assert policies.sha256(str(tmp_path / 'run' / f'{task}.pt')) == policies.sha256(paths[task])
  policies.load_policy(path)


# ---------------------------------------------------------------------------------------------
# Item 8: atomic writes.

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


# ---------------------------------------------------------------------------------------------
# Items 9-10: batched environments whose workers fail.

def test_every_reply_is_read_after_a_worker_raises():
  with vector_env.batched(fake_envs.make_reach, 4, num_workers=2) as env:
    env.reset()
    # Worker 0 raises, worker 1 answers: its reply must not be left for the next call.
    with pytest.raises(AttributeError, match='missing'):
      env.call(getattr, ['missing', '_t', '_t', '_t'])
    assert env.call(getattr, ['_t'] * 4) == [0, 0, 0, 0]
    assert env.step(np.zeros((4, 1))).reward.shape == (4,)
    assert env.call(getattr, ['_t'] * 4) == [1, 1, 1, 1]


@pytest.mark.parametrize('bad, message', [
    (np.array([[0.0], [0.0], [0.0], [np.nan]]), 'environments \\[3\\] contain NaN'),
    (np.array([[0.0], [np.inf], [0.0], [0.0]]), 'environments \\[1\\] contain NaN'),
    (np.zeros((4, 1)) + 1j, 'real numbers'),
    (np.array([['a'], ['b'], ['c'], ['d']]), 'real numbers'),
    (np.zeros((4, 2)), 'shape'),
])
def test_actions_are_checked_before_any_environment_steps(bad, message):
  with vector_env.batched(fake_envs.make_reach, 4) as env:
    env.reset()
    with pytest.raises(ValueError, match=message):
      env.step(bad)
    assert env.call(getattr, ['_t'] * 4) == [0, 0, 0, 0]  # Nothing moved.
    env.step(np.zeros((4, 1)))


class _Fragile(fake_envs.ReachEnv):
  fail = False

  def step(self, action):
    if self.fail:
      raise RuntimeError('the simulator gave up')
    return super().step(action)


def test_a_step_that_fails_partway_marks_the_batch_for_reset():
  with vector_env.batched(_Fragile, 4) as env:
    env.reset()
    env._groups[0].envs[2].fail = True  # pylint: disable=protected-access
    with pytest.raises(RuntimeError, match='gave up'):
      env.step(np.zeros((4, 1)))
    assert env.call(getattr, ['_t'] * 4) == [1, 1, 0, 0]  # Half stepped...
    with pytest.raises(RuntimeError, match='reset'):  # ...so it must be reset first.
      env.step(np.zeros((4, 1)))
    env._groups[0].envs[2].fail = False  # pylint: disable=protected-access
    env.reset()
    env.step(np.zeros((4, 1)))
    assert env.call(getattr, ['_t'] * 4) == [1, 1, 1, 1]


def test_a_worker_killed_by_signal_is_named_with_its_signal():
  env = vector_env.batched(fake_envs.make_reach, 4, num_workers=2)
  try:
    env.reset()
    process = env._groups[1]._process  # pylint: disable=protected-access
    os.kill(process.pid, signal.SIGKILL)
    process.join(timeout=10)
    for _ in range(2):  # Receiving from it, then sending to it: the same clear error.
      with pytest.raises(vector_env.WorkerError) as error:
        env.step(np.zeros((4, 1)))
      assert 'Environment worker 1' in str(error.value)
      assert f'pid {process.pid}' in str(error.value) and 'SIGKILL' in str(error.value)
      env._broken = None  # pylint: disable=protected-access
    with pytest.raises(vector_env.WorkerError, match='worker 1.*SIGKILL'):
      env.call(getattr, ['_t'] * 4)
  finally:
    env.close()


# The parent dies while its worker is busy, so the worker's reply meets a closed pipe.
_ORPHAN = """
import os, signal, sys, time
sys.path.insert(0, {repo!r})
from agents.envs import vector_env
from tests import fake_envs

def slow(env):
  time.sleep(0.5)

if __name__ == '__main__':
  env = vector_env.batched(fake_envs.make_reach, 2, num_workers=1)
  env.reset()
  print(env._groups[0]._process.pid, flush=True)
  env._groups[0].send('call', slow)
  os.kill(os.getpid(), signal.SIGKILL)
"""


def _running(pid):
  try:
    with open(f'/proc/{pid}/stat') as f:
      return f.read().split(')')[-1].split()[0] not in ('Z', 'X')
  except FileNotFoundError:
    return False


def test_workers_exit_quietly_when_the_parent_dies(tmp_path):
  script = tmp_path / 'orphan.py'
  script.write_text(_ORPHAN.format(repo=_REPO))
  parent = subprocess.Popen([sys.executable, str(script)], cwd=str(tmp_path),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
  worker = int(parent.stdout.readline())
  _, err = parent.communicate(timeout=60)  # Returns once the worker has closed stderr too.
  assert parent.returncode == -signal.SIGKILL
  deadline = time.time() + 10
  while _running(worker) and time.time() < deadline:
    time.sleep(0.1)
  assert not _running(worker)
  assert 'Traceback' not in err and 'Error' not in err, err


# ---------------------------------------------------------------------------------------------
# Item 11: task arguments.

@pytest.mark.parametrize('task, kwargs, name', [
    ('walk_pos_x', {'time_limit': float('nan')}, 'time_limit'),
    ('goto', {'time_limit': 0}, 'time_limit'),
    ('walk', {'time_limit': -5.0}, 'time_limit'),
    ('goto', {'time_limit': 'ten'}, 'time_limit'),
    ('walk', {'target_speed': 'fast'}, 'target_speed'),
    ('walk', {'heading': '1.5'}, 'heading'),
    ('walk', {'heading': 1j}, 'heading'),
    ('goto', {'goal_radius': 'half'}, 'goal_radius'),
    ('goto', {'goal': ('one', 'two')}, 'goal'),
    ('goto', {'goal_distance': 'far'}, 'goal_distance'),
])
def test_bad_task_arguments_are_refused_naming_them(task, kwargs, name):
  with pytest.raises(ValueError, match=name):
    locogen_suite.load('locogen_ant', task, task_kwargs=kwargs)


def test_an_infinite_time_limit_means_no_limit():
  env = locogen_suite.load('locogen_ant', 'walk_pos_x',
                           task_kwargs={'time_limit': float('inf'), 'random': 0})
  env.reset()
  for _ in range(250):  # Past the default 10 s (200 steps).
    assert not env.step(np.zeros(8)).last() or math.isfinite(env.physics.data.time)


def test_complex_actions_are_refused_and_change_nothing():
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  env.reset()
  qpos = env.physics.data.qpos.copy()
  with pytest.raises(ValueError, match='real'):
    env.step(np.full(8, 0.5 + 0.5j))
  np.testing.assert_array_equal(env.physics.data.qpos, qpos)
  factory = functools.partial(locogen_suite.load, 'locogen_ant', 'goto')
  with vector_env.batched(lambda i: factory(), 2) as batch:
    batch.reset()
    with pytest.raises(ValueError, match='real'):
      batch.step(np.full((2, 8), 0.5j))


def test_content_hash_is_of_the_content_not_the_archive(tmp_path):
  state = {'weights': torch.arange(4.0), 'steps': 3, 'nested': [1.5, 'x', None, True]}
  a, b = str(tmp_path / 'a.pt'), str(tmp_path / 'b' / 'c.pt')
  checkpointing.save(state, a)
  checkpointing.save(state, b)
  assert hashlib.sha256(open(a, 'rb').read()).digest() == hashlib.sha256(
      open(b, 'rb').read()).digest()  # The archive no longer carries a temporary file's name.
  assert checkpointing.content_hash(state) != checkpointing.content_hash(
      dict(state, steps=3.0))  # 3 and 3.0 are different content.
  with pytest.raises(TypeError, match='Cannot store'):
    checkpointing.save({'x': object()}, a)
