"""Takeover: the pool of start states, walk tasks that start from it, and the switch protocol."""

import dataclasses
import json
import os
import subprocess
import sys

from dm_control import suite
import numpy as np
import pytest

from agents import policies
from agents.policies import primitives
from agents import start_states
from agents.comparison import switch
import locogen_suite
from locogen_suite import locogen_ant

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PRETRAINED = os.path.join(ROOT, 'agents', 'pretrained')
# The primitives of plain networks, each PPO on its own task: what --init_policy fine-tunes on
# that task (the committed ones are one network behind FixedHeading: agents/methods/takeover.py).
PLAIN_PRIMITIVES = os.path.join(PRETRAINED, 'before_takeover')
_RECORDED = ('walk_pos_x', 'walk_neg_y')


@pytest.fixture(scope='module')
def pool_file(tmp_path_factory):
  """A small pool recorded from two primitives, and the path it was saved to."""
  paths = policies.primitive_paths(PRETRAINED, _RECORDED)
  pool = start_states.record(paths, episodes=2, seconds=2.0, per_episode=3, min_speed=1.0,
                             progress=lambda line: None)
  path = str(tmp_path_factory.mktemp('pool') / 'pool.npz')
  start_states.save(path, pool)
  return path, pool


def _env(task_name, path_or_states, probability=1.0, seed=0):
  # dm_control's own loader: the task arguments work for everyone who loads the suite.
  return suite.load('locogen_ant', task_name, task_kwargs={
      'start_states': path_or_states, 'start_probability': probability, 'random': seed})


def test_the_pool_round_trips(pool_file):
  path, pool = pool_file
  loaded = start_states.load(path)
  assert sorted(loaded) == sorted(pool)
  for key, array in pool.items():
    np.testing.assert_array_equal(loaded[key], array)
    assert loaded[key].dtype == array.dtype
  assert loaded['qpos'].shape[1:] == (15,) and loaded['qvel'].shape[1:] == (14,)
  assert list(loaded['sources']) == list(_RECORDED)
  assert os.listdir(os.path.dirname(path)) == ['pool.npz']  # No temporary file is left.


def test_recorded_states_are_at_the_origin_after_reaching_speed(pool_file):
  _, pool = pool_file
  assert len(pool['qpos']) == 2 * 2 * 3  # Every episode reached 1 m/s and gave its 3 states.
  np.testing.assert_array_equal(pool['qpos'][:, :2], 0.0)
  assert np.all(pool['time'] >= 0.5)  # The speed is a 0.5 s mean: none is drawn before.
  headings = [locogen_suite.HEADINGS[pool['sources'][s]] for s in pool['source']]
  np.testing.assert_allclose(pool['heading'], headings)
  assert np.mean(pool['speed']) > 1.0


@pytest.mark.parametrize('task_name', ['walk_pos_y', 'walk'])
def test_an_episode_starts_exactly_in_a_recorded_state(pool_file, task_name):
  # No yaw change: the state is set as recorded, so qpos and qvel are equal bit for bit.
  path, pool = pool_file
  env = _env(task_name, path)
  seen = set()
  for _ in range(6):
    timestep = env.reset()
    index = env.task.start_index
    seen.add(index)
    np.testing.assert_array_equal(env.physics.data.qpos, pool['qpos'][index])
    np.testing.assert_array_equal(env.physics.data.qvel, pool['qvel'][index])
    np.testing.assert_array_equal(timestep.observation['joint_velocities'],
                                  pool['qvel'][index][6:])
  assert len(seen) > 1  # States are drawn per episode.


def test_arrays_and_mappings_are_pools_too(pool_file):
  path, pool = pool_file
  side_by_side = np.concatenate([pool['qpos'], pool['qvel']], axis=1)
  starts = []
  for source in (path, {'qpos': pool['qpos'], 'qvel': pool['qvel']}, side_by_side):
    env = _env('walk_neg_x', source, seed=3)
    env.reset()
    starts.append((env.task.start_index, env.physics.data.qpos.copy()))
  for index, qpos in starts[1:]:
    assert index == starts[0][0]
    np.testing.assert_array_equal(qpos, starts[0][1])


def test_start_probability_mixes_pool_and_rest_starts(pool_file):
  path, _ = pool_file
  env = _env('walk_pos_x', path, probability=0.5)
  indices = []
  for _ in range(30):
    env.reset()
    indices.append(env.task.start_index)
    if env.task.start_index is None:  # A rest start: above the origin at the usual height.
      np.testing.assert_allclose(env.physics.data.qpos[:3], [0, 0, 0.75])
  assert 5 < sum(i is None for i in indices) < 25
  never = _env('walk_pos_x', path, probability=0.0)
  for _ in range(5):
    never.reset()
    assert never.task.start_index is None


def test_without_a_pool_the_seeded_starts_are_unchanged():
  # Nothing more is drawn without a pool, so old seeds give the same episodes.
  plain = locogen_suite.load('locogen_ant', 'walk', task_kwargs={'random': 5})
  given = locogen_suite.load('locogen_ant', 'walk', task_kwargs={'random': 5, 'start_states': None})
  for _ in range(3):
    plain.reset()
    given.reset()
    np.testing.assert_array_equal(plain.physics.data.qpos, given.physics.data.qpos)
    assert plain.task.heading == given.task.heading


def _states(count=3, nq=15, nv=14):
  qpos = np.zeros((count, nq))
  qpos[:, 2], qpos[:, 3] = 0.6, 1.0
  return {'qpos': qpos, 'qvel': np.zeros((count, nv))}


def _with(**changes):
  return dict(_states(), **changes)


@pytest.mark.parametrize('source, message', [
    (_states(nq=14), r'qpos must be \[N, 15\].*nq=15, nv=14.*\(3, 14\)'),
    (_states(nv=15), r'qvel must be \[N, 14\]'),
    (np.zeros((3, 28)), r'must be \[N, 29\].*\(3, 28\)'),
    (_states(count=0), r'N >= 1'),
    (_with(qvel=np.full((3, 14), np.nan)), r'qvel holds NaN or inf'),
    (_with(qvel=np.zeros((2, 14))), r'qpos has 3 states and qvel 2'),
    (_with(qpos=np.zeros((3, 15))), r'unit norm; state 0 has norm 0'),
    (_with(qpos=np.full((3, 15), 'a')), r'qpos must hold real numbers'),
    ({'qpos': _states()['qpos']}, r"lacks \['qvel'\]"),
])
def test_bad_pools_are_refused_naming_the_problem(source, message):
  with pytest.raises(ValueError, match=message):
    _env('walk_pos_x', source)


@pytest.mark.parametrize('probability', [-0.1, 1.5, float('nan'), 'half', [0.5], True])
def test_start_probability_must_be_in_0_1(probability):
  with pytest.raises(ValueError, match='start_probability'):
    _env('walk', _states(), probability=probability)


class _Unpickled:
  """Creates a folder if it is ever unpickled."""

  def __init__(self, marker):
    self.marker = marker

  def __reduce__(self):
    return os.mkdir, (self.marker,)


def test_a_pickle_in_the_file_is_refused_and_never_run(tmp_path):
  marker = str(tmp_path / 'unpickled')
  path = tmp_path / 'evil.npz'
  np.savez(path, qpos=np.array([_Unpickled(marker)], dtype=object), qvel=np.zeros((1, 14)))
  with pytest.raises(ValueError, match='never unpickled'):
    _env('walk_pos_x', str(path))
  assert not os.path.exists(marker)


@pytest.mark.parametrize('content', [None, b'not a zip'])
def test_a_missing_or_unreadable_file_is_refused(tmp_path, content):
  path = tmp_path / 'pool.npz'
  if content is not None:
    path.write_bytes(content)
  with pytest.raises(ValueError, match=r"start_states file '.*pool.npz' cannot be read"):
    locogen_ant.Walk(start_states=str(path))


def _run(*args):
  return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True,
                        timeout=120, check=False)


def test_the_recorder_command_line_writes_a_pool(tmp_path):
  out = str(tmp_path / 'pool.npz')
  done = _run('agents/start_states.py', f'--out={out}', '--policies=walk_pos_x', '--episodes=1',
              '--seconds=1.5', '--min_speed=0.5', '--per_episode=2')
  assert done.returncode == 0, done.stderr
  assert '[1/1] walk_pos_x: 2 states' in done.stdout
  assert start_states.load(out)['qpos'].shape == (2, 15)


def test_the_switch_protocol_runs_end_to_end(tmp_path):
  out = str(tmp_path / 'switch')
  done = _run('-m', 'agents.comparison.switch', f'--pretrained={PRETRAINED}', '--episodes=1',
              '--switch_time=0.2', '--duration=0.4', '--measure_time=0.1', f'--out={out}')
  assert done.returncode == 0, done.stderr
  with open(os.path.join(out, 'switch.json')) as f:
    results = json.load(f)
  names = list(primitives.PRIMITIVE_TASKS)
  assert list(results['primitives']) == names
  assert [(p['from'], p['to']) for p in results['pairs']] == [(a, b) for a in names for b in names]
  assert results['overall']['episodes'] == 12 and results['reference']['episodes'] == 4
  with open(os.path.join(out, 'switch.md')) as f:
    markdown = f.read()
  for name in names:
    assert f'| {name} | ' in markdown
  assert 'Overall, over the 12 switching pairs' in markdown
  assert markdown.strip() in done.stdout
  with open(os.path.join(out, 'switch.png'), 'rb') as f:
    assert f.read(8) == b'\x89PNG\r\n\x1a\n'


def test_switch_counts_falls_before_and_after_the_switch():
  pairs = [{'from': a, 'to': b, 'episodes': 10, 'falls': f + g, 'falls_before_switch': f,
            'falls_after_switch': g, 'speed_last': 2.0}
           for (a, b), (f, g) in {('i', 'i'): (1, 0), ('i', 'j'): (1, 2), ('j', 'i'): (0, 1),
                                  ('j', 'j'): (0, 0)}.items()]
  totals = switch.totals([p for p in pairs if p['from'] != p['to']])
  assert totals['falls'] == 4 and totals['episodes'] == 20
  assert totals['falls_after_switch'] == 3
  assert totals['fall_rate_after_switch'] == pytest.approx(3 / 19)


def test_switch_refuses_impossible_times():
  with pytest.raises(ValueError, match='switch_time < duration'):
    switch.run({}, switch_time=3.0, duration=2.0)


def test_init_policy_starts_from_the_files_network_and_refuses_another():
  import torch  # pylint: disable=g-import-not-at-top
  from agents import networks  # pylint: disable=g-import-not-at-top
  from agents.experiments import training  # pylint: disable=g-import-not-at-top
  path = os.path.join(PLAIN_PRIMITIVES, 'walk_neg_x.pt')
  source = policies.load_policy(path).policy
  fresh = networks.GaussianPolicy(source.config)
  digest = training.initialize_policy(fresh, path)
  assert digest == policies.sha256(path)
  for key, value in source.state_dict().items():
    assert torch.equal(fresh.state_dict()[key], value), key
  other = networks.GaussianPolicy(dataclasses.replace(source.config, hidden=(16, 16)))
  with pytest.raises(ValueError, match='has the network'):
    training.initialize_policy(other, path)


def test_init_log_std_resets_only_the_exploration():
  import torch  # pylint: disable=g-import-not-at-top
  from agents import networks  # pylint: disable=g-import-not-at-top
  from agents.experiments import training  # pylint: disable=g-import-not-at-top
  path = os.path.join(PLAIN_PRIMITIVES, 'walk_pos_y.pt')
  source = policies.load_policy(path).policy
  fresh = networks.GaussianPolicy(source.config)
  training.initialize_policy(fresh, path, log_std=-1.0)
  assert torch.equal(fresh.log_std, torch.full_like(fresh.log_std, -1.0))
  assert not torch.equal(source.log_std, fresh.log_std)
  for key, value in source.state_dict().items():
    if key != 'log_std':
      assert torch.equal(fresh.state_dict()[key], value), key


def _tipped_over(env):
  with env.physics.reset_context():
    env.physics.data.qpos[3:7] = [0, 1, 0, 0]  # Upside down about x.


@pytest.mark.parametrize('fall_cost', [0.0, 25.0])
def test_the_step_that_falls_earns_minus_the_fall_cost(fall_cost):
  env = suite.load('locogen_ant', 'walk_neg_y', task_kwargs={'fall_cost': fall_cost, 'random': 0})
  env.reset()
  _tipped_over(env)
  step = env.step(np.zeros(8))
  assert step.last() and step.discount == 0
  assert step.reward == -fall_cost
  physics = env.physics
  batch = env.task.rollout_reward(physics.data.qpos[None], physics.data.qvel[None], None)
  np.testing.assert_allclose(batch, [-fall_cost])
  upright = suite.load('locogen_ant', 'walk_neg_y', task_kwargs={'fall_cost': fall_cost,
                                                                  'random': 0})
  upright.reset()
  assert upright.step(np.zeros(8)).reward > 0  # Upright, the reward is the plain one.


@pytest.mark.parametrize('fall_cost', [-1.0, float('nan'), 'high'])
def test_fall_cost_must_be_a_non_negative_number(fall_cost):
  with pytest.raises(ValueError, match='fall_cost'):
    suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'fall_cost': fall_cost})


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
                        (['--task=goto', '--fall_cost=5'], 'for the walk tasks'),
                        (['--fall_cost=-5'], 'must be >= 0'),
                        (['--init_log_std=-1'], 'needs --init_policy'),
                        (['--agent=sac', f'--init_policy={pool_file[0]}'], 'is for the agents')):
    refused = subprocess.run([sys.executable, os.path.join(ROOT, 'agents', 'run.py'), *args,
                              f'--workdir={tmp_path / "refused"}'], capture_output=True,
                             text=True, cwd=ROOT, timeout=120)
    assert refused.returncode != 0 and message in refused.stderr, refused.stderr
    assert 'Traceback' not in refused.stderr


def torch_load(path):
  from agents.utils import checkpointing  # pylint: disable=g-import-not-at-top
  return checkpointing.load(str(path))
