"""agents/envs/vector_env.py: batched environments, in process and on worker processes, and
workers that fail (issue 9, items 9-10): errors, bad actions, a step that fails partway, a worker
killed by a signal, a parent that dies.
"""

import functools
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from agents.envs import environments
from agents.envs import vector_env
from tests import fake_envs
from tests import helpers

_REPO = helpers.REPO


def test_batched_environment_workers_match_in_process():
  results = []
  for workers in (0, 2):
    with vector_env.batched(fake_envs.make_reach, 4, num_workers=workers) as env:
      timestep = env.reset()
      trace = [timestep.observation['state']]
      for i in range(25):
        timestep = env.step(np.full((4, 1), np.sin(i)))
        trace.append(timestep.observation['state'])
        trace.append(timestep.reward)
      results.append(trace)
      with pytest.raises(ValueError, match='shape'):
        env.step(np.zeros((3, 1)))
  for a, b in zip(*results):
    np.testing.assert_array_equal(a, b)


def test_worker_errors_reach_the_caller():
  factory = functools.partial(environments.make_environment, 'locogen_ant', 'walk_pos_x', {}, 0)
  with vector_env.batched(factory, 2, num_workers=1) as env:
    env.reset()
    with pytest.raises(ValueError, match='NaN'):
      env.step(np.full((2, 8), np.nan))
    env.reset()  # The worker survives the error.
    assert env.step(np.zeros((2, 8))).reward.shape == (2,)


# ---------------------------------------------------------------------------------------------
# Workers that fail (issue 9, items 9-10).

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
