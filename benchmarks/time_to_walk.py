r"""Time to walk: how fast `agents/run.py` makes a walk_pos_x policy that walks, in wall time.

  python benchmarks/time_to_walk.py --checkouts=../before,. [--seeds=0,1,2] [--minutes=10] \
      [--flags='--learner=num_epochs=5'] [--out=results/time_to_walk]
  python benchmarks/time_to_walk.py --evaluate_only --out=results/time_to_walk

Each run is `python CHECKOUT/agents/run.py --task=walk_pos_x --seed=S` with the checkout's
defaults (and --flags), stopped with SIGTERM after --minutes of wall time from its start, so
start-up counts. While it trains, every policy.pt it writes (one per --snapshot_every seconds)
is copied as OUT/LABEL_sSEED/policy_WALLs.pt. Each snapshot is then evaluated deterministically
by this checkout's agents/evaluate.py (--episodes each; the last one --final_episodes), the same
seeded episodes for all. It writes OUT/curves.json and OUT/curves.png (speed and fall rate
against wall time, every run) and prints, for every run, the last snapshot's speed and falls and
the first wall time at which a snapshot walked at --speed with no falls; then each checkout's
median of that time as a ratio to the first checkout's. Runs go one at a time, on both cores.
"""

import glob
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time

from absl import app
from absl import flags
import numpy as np

flags.DEFINE_list('checkouts', ['.'], 'Repository roots whose agents/run.py to time.')
flags.DEFINE_list('labels', None, 'A name per checkout (default: its folder name).')
flags.DEFINE_list('seeds', ['0', '1', '2'], 'Seeds, each one run per checkout.')
flags.DEFINE_float('minutes', 10.0, 'Wall time each run gets.', lower_bound=0.1)
flags.DEFINE_string('flags', '', 'More flags for every run.py, as a shell would split them, '
                    'e.g. "--num_envs=256 --learner=num_epochs=5,rollout_length=16".')
flags.DEFINE_integer('snapshot_every', 30, 'Seconds between policy snapshots (the runs\' '
                     '--checkpoint_interval).', lower_bound=1)
flags.DEFINE_integer('episodes', 5, 'Deterministic episodes per snapshot.', lower_bound=1)
flags.DEFINE_integer('final_episodes', 20, 'Deterministic episodes for a run\'s last snapshot.',
                     lower_bound=1)
flags.DEFINE_float('speed', 2.5, 'Speed (m/s) that counts as walking, with no falls.')
flags.DEFINE_string('out', 'results/time_to_walk', 'Folder of the snapshots, curves.json/.png.')
flags.DEFINE_bool('evaluate_only', False, 'Only evaluate and plot the snapshots already in --out.')
FLAGS = flags.FLAGS

_SNAPSHOT = re.compile(r'policy_(\d+)s\.pt$')
_REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _last_wall_seconds(workdir):
  """The wall seconds of the run's last learner update (its learner.csv), or None."""
  try:
    with open(os.path.join(workdir, 'learner.csv')) as f:
      header, last = f.readline().strip().split(','), None
      for line in f:
        last = line
    return None if last is None else float(last.strip().split(',')[header.index('wall_seconds')])
  except (OSError, ValueError):
    return None


def train(checkout, seed, folder):
  """Runs run.py for --minutes, copying each policy.pt it writes into `folder`."""
  os.makedirs(folder, exist_ok=True)
  workdir = os.path.join(folder, 'run')
  command = [sys.executable, os.path.join(checkout, 'agents', 'run.py'), '--task=walk_pos_x',
             f'--seed={seed}', f'--workdir={workdir}', '--eval_episodes=0',
             f'--checkpoint_interval={FLAGS.snapshot_every}'] + shlex.split(FLAGS.flags)
  with open(os.path.join(folder, 'run.log'), 'w') as log:
    started = time.time()
    process = subprocess.Popen(command, cwd=checkout, stdout=log, stderr=subprocess.STDOUT)
    policy, seen = os.path.join(workdir, 'policy.pt'), None
    deadline = started + 60 * FLAGS.minutes
    while True:
      finished = process.poll() is not None
      if not finished and time.time() >= deadline:
        process.send_signal(signal.SIGTERM)  # run.py saves its checkpoint and policy, then exits.
        process.wait()
        finished = True
      stamp = os.path.getmtime(policy) if os.path.exists(policy) else None
      if stamp is not None and stamp != seen:
        time.sleep(0.5)  # Written atomically; let the learner.csv row of that update land too.
        seen = os.path.getmtime(policy)
        # Named by the time since run.py started, so start-up counts.
        wall = int(round(seen - started))
        with open(policy, 'rb') as source:
          data = source.read()
        target = os.path.join(folder, f'policy_{wall:04d}s.pt')
        with open(target + '.tmp', 'wb') as copy:
          copy.write(data)
        os.replace(target + '.tmp', target)
      if finished:
        break
      time.sleep(1)
  print(f'  {os.path.basename(folder)}: trained {time.time() - started:.0f} s '
        f'(last update at {_last_wall_seconds(workdir) or 0:.0f} s of training)', flush=True)


def evaluate(path, episodes):
  """Deterministic metrics of a policy file on walk_pos_x, from agents/evaluate.py."""
  command = [sys.executable, os.path.join(_REPOSITORY, 'agents', 'evaluate.py'),
             f'--policy={path}', '--task=walk_pos_x', f'--episodes={episodes}', '--seed=0',
             '--json=-']
  output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
  return json.loads(output)


def evaluate_all(out, cache):
  """{run: [{wall_s, speed, drift, fall_rate, episodes}, ...]} for every run folder in `out`."""
  curves = {}
  for folder in sorted(glob.glob(os.path.join(out, '*_s*'))):
    # By wall time: as strings, policy_1026s.pt would come before policy_60s.pt.
    snapshots = sorted((p for p in os.listdir(folder) if _SNAPSHOT.match(p)),
                       key=lambda p: int(_SNAPSHOT.match(p).group(1)))
    rows = []
    for number, name in enumerate(snapshots):
      episodes = FLAGS.final_episodes if number == len(snapshots) - 1 else FLAGS.episodes
      key = f'{os.path.basename(folder)}/{name}/{episodes}'
      if key not in cache:
        metrics = evaluate(os.path.join(folder, name), episodes)
        cache[key] = {'wall_s': int(_SNAPSHOT.match(name).group(1)), 'episodes': episodes,
                      'speed': metrics['mean_speed'], 'drift': metrics['mean_drift'],
                      'fall_rate': metrics['fall_rate']}
      rows.append(cache[key])
    curves[os.path.basename(folder)] = rows
  return curves


def first_walking(rows):
  """The first wall time whose snapshot walks at --speed without a fall, or None."""
  for row in rows:
    if row['speed'] >= FLAGS.speed and row['fall_rate'] == 0:
      return row['wall_s']
  return None


def plot(curves, path):
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use('Agg')
  from matplotlib import pyplot as plt  # pylint: disable=g-import-not-at-top
  figure, (speed_axis, fall_axis) = plt.subplots(1, 2, figsize=(11, 4))
  labels = sorted({run.rsplit('_s', 1)[0] for run in curves})
  colours = dict(zip(labels, plt.rcParams['axes.prop_cycle'].by_key()['color']))
  for run, rows in curves.items():
    label = run.rsplit('_s', 1)[0]
    minutes = [row['wall_s'] / 60 for row in rows]
    speed_axis.plot(minutes, [row['speed'] for row in rows], color=colours[label], alpha=0.8,
                    label=run)
    fall_axis.plot(minutes, [100 * row['fall_rate'] for row in rows], color=colours[label],
                   alpha=0.8, label=run)
  speed_axis.axhline(FLAGS.speed, color='grey', linestyle=':')
  speed_axis.axvline(10, color='grey', linestyle=':')
  speed_axis.set(xlabel='wall time since run.py started (min)', ylabel='speed along +x (m/s)',
                 title='walk_pos_x: deterministic speed')
  fall_axis.set(xlabel='wall time since run.py started (min)', ylabel='falls (% of episodes)',
                title='walk_pos_x: deterministic falls')
  speed_axis.legend(fontsize=7)
  figure.tight_layout()
  figure.savefig(path + '.tmp.png', dpi=110)
  os.replace(path + '.tmp.png', path)


def main(argv):
  del argv
  out = os.path.abspath(FLAGS.out)
  os.makedirs(out, exist_ok=True)
  checkouts = [os.path.abspath(c) for c in FLAGS.checkouts]
  labels = FLAGS.labels or [os.path.basename(c) or c for c in checkouts]
  if len(labels) != len(checkouts):
    raise app.UsageError('--labels needs one name per checkout.')
  if not FLAGS.evaluate_only:
    print(f'walk_pos_x, {FLAGS.minutes:g} min a run, seeds {",".join(FLAGS.seeds)}, '
          f'{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}', flush=True)
    for seed in FLAGS.seeds:  # Checkouts alternate, so both meet the same machine load.
      for checkout, label in zip(checkouts, labels):
        train(checkout, seed, os.path.join(out, f'{label}_s{seed}'))
  cache_path = os.path.join(out, 'curves.json')
  cache = {}
  if os.path.exists(cache_path):
    with open(cache_path) as f:
      cache = json.load(f).get('snapshots', {})
  curves = evaluate_all(out, cache)
  with open(cache_path + '.tmp', 'w') as f:
    json.dump({'speed': FLAGS.speed, 'curves': curves, 'snapshots': cache}, f, indent=1)
  os.replace(cache_path + '.tmp', cache_path)
  plot(curves, os.path.join(out, 'curves.png'))

  print(f'{"run":24} {"last snapshot":>13} {"speed":>6} {"falls":>6} '
        f'{"first at " + format(FLAGS.speed, "g") + " m/s, no falls":>28}')
  times = {}
  for run, rows in curves.items():
    last, first = rows[-1], first_walking(rows)
    times.setdefault(run.rsplit('_s', 1)[0], []).append(np.inf if first is None else first)
    print(f'{run:24} {last["wall_s"]:>11} s {last["speed"]:6.2f} {100 * last["fall_rate"]:5.0f}% '
          f'{"never" if first is None else f"{first} s":>28}')
  medians = {label: float(np.median(values)) for label, values in times.items()}
  baseline = medians.get(labels[0])
  for label, median in medians.items():
    ratio = '' if not baseline or not np.isfinite(baseline) else f'  ({median / baseline:.2f}x)'
    print(f'median time to walk, {label}: '
          f'{"never" if not np.isfinite(median) else f"{median:.0f} s"}{ratio}')


if __name__ == '__main__':
  app.run(main)
