"""Per-step traces of every pretrained controller and of a short training run of every method.

A restructure that moves code must not change what it computes. Recorded before and after on
the same install, the two trace files must be equal bit for bit:

  python benchmarks/behaviour_traces.py --out=/tmp/before.npz        # at the commit before
  python benchmarks/behaviour_traces.py --out=/tmp/after.npz --compare=/tmp/before.npz

A change that moves only float rounding (an op computed another way) is compared with
`--tolerance=T`: numbers (the logs' columns included) may then differ by at most T, relative to
max(1, |value|), and it prints the largest difference of each trace that is not equal bit for
bit. A training run amplifies any change of rounding: its next rollout acts with other weights,
and the physics takes the difference from 1e-7 to whole trajectories within a few hundred
steps. So a change to the update is compared on one update (`--run_steps=128`).

A controller's trace is its actions, rewards and observations over `--steps` control steps of
its task from seed 0 (the planner's over fewer). A method's trace is every tensor of the policy
file a tiny run writes (a few thousand steps, 2 environments, one process) and its learner log
without the wall-clock columns. Exits 1, naming each trace that differs, when they are not equal.
"""

import glob
import csv
import os
import sys
import tempfile

from absl import app
from absl import flags
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import agents  # pylint: disable=g-import-not-at-top,wrong-import-position
import locogen_suite  # pylint: disable=g-import-not-at-top,wrong-import-position

try:  # The runner's module after the restructure of issue 22, and before it.
  from agents.experiments import config as _config  # pylint: disable=g-import-not-at-top
  from agents.experiments import runner as _runner  # pylint: disable=g-import-not-at-top
  TrainConfig, train = _config.TrainConfig, _runner.train
except ImportError:
  from agents import experiments as _experiment  # pylint: disable=g-import-not-at-top
  TrainConfig, train = _experiment.TrainConfig, _experiment.train

FLAGS = flags.FLAGS
flags.DEFINE_string('out', None, 'Where to write the traces (.npz).', required=True)
flags.DEFINE_string('compare', None, 'A trace file to compare with, bit for bit.')
flags.DEFINE_float('tolerance', 0.0, 'With --compare: the largest difference allowed, relative '
                   'to max(1, |value|); 0 asks for equality bit for bit.', lower_bound=0.0)
flags.DEFINE_integer('steps', 60, 'Control steps per controller.', lower_bound=1)
flags.DEFINE_string('only', '', 'Comma-separated trace-name prefixes to record (default all).')
flags.DEFINE_integer('run_steps', None, 'Caps the tiny runs\' control steps: 128 is one PPO update '
                     '(2 environments x 64 steps), whose rollout a change of float rounding in the '
                     'update cannot reach, so its result is comparable within a tolerance.',
                     lower_bound=1)

_PRETRAINED = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'agents',
                           'pretrained')
_WALL_COLUMNS = ('wall_seconds', 'planner_real_time_factor', 'time', 'steps_per_second')
# Tiny runs of every method: (agent, task, TrainConfig fields).
_PLANNER_SETTINGS = {'num_samples': 8, 'horizon': 0.3}
_RUNS = (
    ('ppo', 'walk_pos_x', dict(num_steps=512)),
    ('reinforce', 'walk_pos_x', dict(num_steps=512)),
    ('flat', 'goto', dict(num_steps=512)),
    ('sac', 'walk_pos_x', dict(num_steps=300, learner_overrides={'warmup_steps': 100})),
    ('selector', 'goto', dict(num_steps=800)),
    ('steer', 'goto', {}),
    ('takeover', 'walk', dict(num_steps=256)),
    ('block_alternate', 'goto', dict(learner_overrides={
        'num_cycles': 1, 'rl_steps': 128, 'samples_per_primitive': 16, 'regression_epochs': 2,
        'regression_batch_size': 32, 'general_hidden': '16x16'})),
    ('block_alternate_to', 'goto', dict(learner_overrides=dict(
        _PLANNER_SETTINGS, num_cycles=1, labels_per_task=8, regression_epochs=2,
        general_hidden='16x16', eval_seconds=0.5, eval_goto_episodes=1))),
    ('distill', 'goto', dict(learner_overrides=dict(
        _PLANNER_SETTINGS, iterations=1, labels_per_iteration=20, eval_episodes=1,
        regression_epochs=2))),
)


def _wanted(name):
  prefixes = [p for p in FLAGS.only.split(',') if p]
  return not prefixes or any(name.startswith(p) for p in prefixes)


def _task_of(path):
  """The task a controller file is run on: its own walk task, else goto."""
  name = os.path.basename(path)[:-len('.pt')]
  return name if name in locogen_suite.HEADINGS else ('walk' if name.startswith('walk') else 'goto')


def _episode(policy, task, steps):
  env = locogen_suite.load('locogen_ant', task, task_kwargs={'random': 0})
  time_step = env.reset()
  rows = {'action': [], 'reward': [], 'observation': []}
  for _ in range(steps):
    action = np.asarray(policy(time_step), np.float64)
    time_step = env.step(action)
    rows['action'].append(action)
    rows['reward'].append(float(time_step.reward or 0.0))
    rows['observation'].append(np.concatenate(
        [np.ravel(v) for _, v in sorted(time_step.observation.items())]))
    if time_step.last():
      time_step = env.reset()
  return {key: np.asarray(value) for key, value in rows.items()}


def controller_traces(steps):
  traces = {}
  files = sorted(glob.glob(os.path.join(_PRETRAINED, '*.pt')) +
                 glob.glob(os.path.join(_PRETRAINED, '*', '*.pt')))
  for path in files:
    name = 'controller/' + os.path.relpath(path, _PRETRAINED)
    if not _wanted(name):
      continue
    for key, value in _episode(agents.load_policy(path), _task_of(path), steps).items():
      traces[f'{name}/{key}'] = value
    print(f'{name}: {steps} steps', flush=True)
  if _wanted('controller/planner'):
    env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
    planner = agents.mpc_policy(env, num_samples=16, horizon=0.3, seed=0)
    try:
      time_step = env.reset()
      actions = []
      for _ in range(min(steps, 10)):
        actions.append(np.asarray(planner(time_step), np.float64))
        time_step = env.step(actions[-1])
    finally:
      planner.close()
    traces['controller/planner/action'] = np.asarray(actions)
    print('controller/planner: 10 steps', flush=True)
  return traces


def _log_rows(path):
  if not os.path.exists(path):
    return np.zeros(0)
  with open(path, newline='') as f:
    rows = list(csv.reader(f))
  if not rows:
    return np.zeros(0)
  keep = [i for i, column in enumerate(rows[0]) if column not in _WALL_COLUMNS]
  return np.asarray([[row[i] for i in keep if i < len(row)] for row in rows], dtype=object)


def run_traces():
  traces = {}
  for agent, task, fields in _RUNS:
    name = f'run/{agent}'
    if not _wanted(name):
      continue
    with tempfile.TemporaryDirectory() as workdir:
      fields = dict(dict(num_envs=2, num_workers=0, hidden=(16, 16)), **fields)
      if FLAGS.run_steps and 'num_steps' in fields:
        fields['num_steps'] = min(fields['num_steps'], FLAGS.run_steps)
      config = TrainConfig(task=task, agent=agent, workdir=workdir, eval_episodes=0, **fields)
      path = train(config, progress=False)
      state = torch.load(path, weights_only=True)
      tensors = _tensors(state)
      for key, value in sorted(tensors.items()):
        traces[f'{name}/policy/{key}'] = value
      for log in sorted(glob.glob(os.path.join(workdir, '*.csv'))):
        if os.path.basename(log) != 'episodes.csv':  # Its rows carry wall times per episode.
          traces[f'{name}/log/{os.path.basename(log)}'] = _log_rows(log).astype(str)
      episodes = _log_rows(os.path.join(workdir, 'episodes.csv'))
      traces[f'{name}/log/episodes.csv'] = episodes.astype(str)
    print(f'{name}: {len(tensors)} tensors', flush=True)
  return traces


def _tensors(value, prefix=''):
  """Every tensor and number of a policy file's state, by its path of keys."""
  found = {}
  if isinstance(value, torch.Tensor):
    found[prefix or 'value'] = value.detach().cpu().numpy()
  elif isinstance(value, dict):
    for key, item in value.items():
      found.update(_tensors(item, f'{prefix}/{key}' if prefix else str(key)))
  elif isinstance(value, (list, tuple)):
    for i, item in enumerate(value):
      found.update(_tensors(item, f'{prefix}/{i}'))
  elif isinstance(value, (int, float, bool)):
    found[prefix] = np.asarray(value)
  return found


def _numbers(array):
  """`array` as float64, its strings (the logs' cells) parsed; None where it holds text."""
  try:
    return np.asarray(array, dtype=np.float64)
  except ValueError:
    return None


def _cell_difference(a, b):
  if a == b:
    return 0.0
  x, y = _numbers(a), _numbers(b)
  return np.inf if x is None or y is None else difference(x, y)


def difference(a, b):
  """The largest difference of two traces relative to max(1, |b|); inf when they cannot be
  compared as numbers (other shapes, text that differs)."""
  if a.shape != b.shape:
    return np.inf
  x, y = _numbers(a), _numbers(b)
  if x is None or y is None:  # A log: its header and text cells must be equal, numbers close.
    return max((_cell_difference(p, q) for p, q in zip(a.ravel(), b.ravel())), default=0.0)
  if x.size == 0:
    return 0.0
  both_nan = np.isnan(x) & np.isnan(y)
  gap = np.where(both_nan, 0.0, np.abs(x - y) / np.maximum(1.0, np.abs(y)))
  return float(np.nan_to_num(gap, nan=np.inf).max())


def compare(traces, other, tolerance=0.0):
  """[(name, largest difference)] of the traces that are not equal bit for bit and differ by
  more than `tolerance` (inf: missing from one side)."""
  differ = [(key, np.inf) for key in sorted(set(traces) ^ set(other))]
  for key in sorted(set(traces) & set(other)):
    a, b = traces[key], other[key]
    if a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b):
      continue
    gap = difference(a, b)
    if not tolerance or gap > tolerance:
      differ.append((key, gap))
    else:
      print(f'  within tolerance: {key} (largest difference {gap:.2e})')
  return differ


def main(argv):
  del argv
  os.environ.setdefault('MUJOCO_GL', 'egl')
  traces = dict(controller_traces(FLAGS.steps), **run_traces())
  tmp = FLAGS.out + '.tmp.npz'
  np.savez(tmp, **traces)
  os.replace(tmp, FLAGS.out)
  print(f'{len(traces)} traces -> {FLAGS.out}')
  if FLAGS.compare:
    with np.load(FLAGS.compare, allow_pickle=False) as f:
      other = {key: f[key] for key in f.files}
    if FLAGS.only:
      other = {key: value for key, value in other.items() if _wanted(key)}
    differ = compare(traces, other, FLAGS.tolerance)
    if differ:
      print(f'{len(differ)} of {len(traces)} traces differ from {FLAGS.compare}:')
      for key, gap in differ:
        print(f'  {key} (largest difference {gap:.2e})')
      sys.exit(1)
    print(f'all {len(traces)} traces equal {FLAGS.compare} '
          + (f'within {FLAGS.tolerance:g}' if FLAGS.tolerance else 'bit for bit'))


if __name__ == '__main__':
  app.run(main)
