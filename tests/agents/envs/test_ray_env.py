"""agents/envs/ray_env.py, environments on Ray actors (issue 13): the batches of local workers, and
actors that die.

The fake environments below are unpickled in Ray's worker processes, which import this module:
so it imports torch (through agents.experiments) only inside the tests that train.

The tests share one local Ray of two CPUs, `ray.init(num_cpus=2)`, started once for the module.
They skip, saying why, where Ray is not installed (`pip install -e '.[distributed]'`); the checks
of the configuration (tests/agents/experiments/test_config.py) run without it.
"""

import csv
import functools
import os
import subprocess
import sys
import threading
import time

import dm_env
import numpy as np
import pytest

from agents.envs import environments
from agents.envs import ray_env
from agents.envs import vector_env
from tests import fake_envs
from tests import helpers

_REPO = helpers.REPO
_FIRST, _MID, _LAST = (int(t) for t in dm_env.StepType)


@pytest.fixture(name='ray', scope='module')
def _ray():
  ray = pytest.importorskip(
      'ray', reason="Ray is not installed (pip install -e '.[distributed]')")
  ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
  yield ray
  ray.shutdown()


def _assert_same(a, b):
  """Two batched timesteps are equal, field by field."""
  for field in ('step_type', 'reward', 'discount'):
    np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
  assert a.observation.keys() == b.observation.keys()
  for key in a.observation:
    np.testing.assert_array_equal(a.observation[key], b.observation[key], err_msg=key)


def _slice(timestep, part):
  return dm_env.TimeStep(timestep.step_type[part], timestep.reward[part],
                         timestep.discount[part],
                         {k: v[part] for k, v in timestep.observation.items()})


def _pid(unused_env):
  return os.getpid()


def _pid_after(env, seconds):
  time.sleep(seconds)
  return _pid(env)


def _alive(pid):
  try:
    with open(f'/proc/{pid}/stat') as f:
      return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
  except FileNotFoundError:
    return False


def _kill(ray, remote, number):
  """`ray.kill`s actor `number` and waits for its process to end (ray.kill returns at once)."""
  pid = list(dict.fromkeys(remote.call(_pid)))[number]  # The actors' pids, in slice order.
  ray.kill(remote.actors[number], no_restart=False)
  deadline = time.time() + 20
  while _alive(pid) and time.time() < deadline:
    time.sleep(0.02)


# ---------------------------------------------------------------------------------------------
# The semantics of BatchedEnvironment.

def test_same_batches_as_local_workers(ray):
  del ray
  factory = functools.partial(environments.make_environment, 'locogen_ant', 'walk', {}, 3)
  actions = np.random.default_rng(0).uniform(-1, 1, (120, 5, 8))
  info = environments.command_velocity
  with vector_env.batched(factory, 5, 0, info=info) as local, \
       ray_env.RayBatchedEnvironment(factory, 5, 2, info=info) as remote:  # Slices of 3, 2.
    assert remote.observation_spec() == local.observation_spec()
    assert remote.action_spec() == local.action_spec()
    _assert_same(remote.reset(), local.reset())
    ends = 0
    for action in actions:
      timestep = local.step(action)
      _assert_same(remote.step(action), timestep)
      assert remote.info.keys() == local.info.keys() == {'speed', 'drift'}
      for key in local.info:
        np.testing.assert_array_equal(remote.info[key], local.info[key])
      ends += int((timestep.step_type == _LAST).sum())
    assert ends > 0  # The auto-reset after LAST was compared too.
    for mine, theirs in zip(remote.random_states(), local.random_states()):
      np.testing.assert_array_equal(mine[1], theirs[1])
    assert len(set(remote.call(_pid))) == 2 and os.getpid() not in remote.call(_pid)


def _rows(path, leave_out):
  with open(path, newline='') as f:
    return [{k: v for k, v in row.items() if k not in leave_out} for row in csv.DictReader(f)]


def _experiment():
  from agents import experiments  # pylint: disable=g-import-not-at-top
  return experiments


def _tiny_run(workdir, **actors):
  experiments = _experiment()
  config = experiments.TrainConfig(task='walk_pos_x', num_envs=2, num_workers=0, num_steps=256,
                                  hidden=(16, 16), workdir=str(workdir), eval_episodes=0,
                                  **actors)
  return experiments.train(config, progress=False)


def test_same_training_run_as_local_workers(ray, tmp_path, monkeypatch):
  del ray
  # Local workers, not the default rollout batch: its observations and rewards equal the suite's
  # only to rounding, so a training's later steps part from the actors' in the last digits.
  from agents.envs import rollout_env  # pylint: disable=g-import-not-at-top
  monkeypatch.setattr(rollout_env, 'unsupported', lambda *unused: 'workers')
  _tiny_run(tmp_path / 'local')
  _tiny_run(tmp_path / 'ray', actors='ray', num_actors=2)
  timing = {'steps_per_second', 'wall_seconds'}
  for log in ('episodes.csv', 'learner.csv'):
    local, remote = (_rows(tmp_path / run / log, timing) for run in ('local', 'ray'))
    assert local and remote == local, log


class _Faulty(fake_envs.CountingEnv):
  """A CountingEnv whose environment 3 raises on its second step."""

  def __init__(self, index):
    super().__init__(length=5)
    self._index = index

  def step(self, action):
    if self._index == 3 and self._t == 1:
      raise ArithmeticError('environment 3 cannot take its second step')
    return super().step(action)


def _unbuildable(index):
  if index == 2:
    raise FileNotFoundError('no model for environment 2')
  return fake_envs.CountingEnv()


def test_same_errors_as_local_workers(ray):
  del ray
  with vector_env.batched(_Faulty, 4, 2) as local, \
       ray_env.RayBatchedEnvironment(_Faulty, 4, num_actors=2) as remote:
    for env in (local, remote):
      env.reset()
      with pytest.raises(ValueError, match=r'Expected actions of shape \(4, 1\)'):
        env.step(np.zeros((3, 1)))
      with pytest.raises(ValueError, match=r'Actions of environments \[1\] contain NaN'):
        env.step(np.array([[0.0], [np.nan], [0.0], [0.0]]))
      with pytest.raises(ValueError, match='real numbers'):
        env.step(np.full((4, 1), 1j))
      env.step(np.zeros((4, 1)))
      with pytest.raises(ArithmeticError, match='cannot take its second step'):
        env.step(np.zeros((4, 1)))
      with pytest.raises(RuntimeError, match='A step failed partway'):
        env.step(np.zeros((4, 1)))
      assert env.reset().step_type.tolist() == [_FIRST] * 4
  with pytest.raises(FileNotFoundError, match='no model for environment 2'):
    with ray_env.RayBatchedEnvironment(_unbuildable, 4, num_actors=2) as remote:
      remote.reset()


# ---------------------------------------------------------------------------------------------
# Actors that die.

def test_a_killed_actor_is_restarted_and_its_episodes_truncated(ray, capsys):
  actions = np.random.default_rng(1).uniform(-1, 1, (60, 4, 1))
  first, second = slice(0, 2), slice(2, 4)  # The two actors' slices.
  with vector_env.batched(fake_envs.make_reach, 4, 0) as local, \
       ray_env.RayBatchedEnvironment(fake_envs.make_reach, 4, num_actors=2) as remote:
    _assert_same(remote.reset(), local.reset())
    steps = iter(actions)

    def step(check=True):
      action = next(steps)
      mine, theirs = remote.step(action), local.step(action)
      if check:  # The other actor's slice never notices.
        _assert_same(_slice(mine, second), _slice(theirs, second))
      return mine

    for _ in range(5):
      before = step()
    capsys.readouterr()

    # Killed between steps: the episodes in progress end with a truncation that moved nothing,
    # and new ones start at the next step.
    _kill(ray, remote, 0)
    cut = step()
    assert cut.step_type[first].tolist() == [_LAST, _LAST]
    assert cut.reward[first].tolist() == [0, 0] and cut.discount[first].tolist() == [1, 1]
    np.testing.assert_array_equal(cut.observation['state'][first],
                                  before.observation['state'][first])
    assert step().step_type[first].tolist() == [_FIRST, _FIRST]
    warnings = [line for line in capsys.readouterr().err.splitlines() if 'warning' in line]
    assert len(warnings) == 1, warnings
    assert 'Environment actor 0 (environments 0-1' in warnings[0]
    assert 'died' in warnings[0] and 'worker-*-' in warnings[0]
    assert remote.restarts == 1

    # Killed just after its episodes ended: they start new ones at once.
    while True:
      timestep = step()
      if timestep.step_type[0] == _LAST:
        break
    _kill(ray, remote, 0)
    assert step().step_type[first].tolist() == [_FIRST, _FIRST]
    assert step().step_type[first].tolist() == [_MID, _MID]

    # Killed while it works: the call is answered by the restarted actor, and the next step
    # starts new episodes.
    old = remote.call(_pid)[0]
    threading.Timer(0.3, ray.kill, (remote.actors[0],), {'no_restart': False}).start()
    new = remote.call(_pid_after, [0.6] * 4)[0]
    assert new != old
    assert step(check=False).step_type[first].tolist() == [_LAST, _LAST]
    assert step(check=False).step_type[first].tolist() == [_FIRST, _FIRST]
    assert remote.restarts == 3
    assert capsys.readouterr().err.count('warning:') == 2


def test_an_actor_out_of_restarts_raises_worker_error(ray):
  with ray_env.RayBatchedEnvironment(fake_envs.make_reach, 4, 2, max_restarts=0) as remote:
    remote.reset()
    _kill(ray, remote, 1)
    with pytest.raises(vector_env.WorkerError,
                       match=r'Environment actor 1 \(environments 2-3.*was not restarted'):
      remote.step(np.zeros((4, 1)))


def test_a_training_run_survives_a_killed_actor(ray, tmp_path, monkeypatch, capsys):
  step, calls = ray_env.RayBatchedEnvironment.step, []

  def step_and_kill(self, actions):
    calls.append(1)
    if len(calls) == 70:  # Mid-rollout: the first update comes after 64 steps.
      ray.kill(self.actors[0], no_restart=False)
    return step(self, actions)

  monkeypatch.setattr(ray_env.RayBatchedEnvironment, 'step', step_and_kill)
  policy = _tiny_run(tmp_path, actors='ray', num_actors=2)
  assert os.path.exists(policy)
  warnings = [line for line in capsys.readouterr().err.splitlines() if 'warning' in line]
  assert len(warnings) == 1 and 'was restarted' in warnings[0], warnings
  episodes = _rows(tmp_path / 'episodes.csv', ())
  assert int(episodes[-1]['steps']) <= 256 + 2
  assert len(_rows(tmp_path / 'learner.csv', ())) == 2


def test_default_runs_do_not_import_ray():
  code = ('import sys; from agents import run, experiments; '
          'from agents.experiments import training; print("ray" in sys.modules)')
  result = subprocess.run([sys.executable, '-c', code], cwd=_REPO, capture_output=True,
                          text=True, timeout=120, check=True)
  assert result.stdout.strip() == 'False'
