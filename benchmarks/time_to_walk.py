r"""Time to walk: how many control steps, and how much wall time, `agents/run.py` takes to make
a walk_pos_x policy that walks.

  python benchmarks/time_to_walk.py --checkouts=../before,. [--seeds=0,1,2] [--minutes=10] \
      [--flags='--learner=num_epochs=5'] [--out=results/time_to_walk]
  python benchmarks/time_to_walk.py --num_steps=5000000 --seeds=0,1,2,3,4 --speed=2.6 \
      --slowest=2.0 --flags=--recipe=walk_in_ten_minutes --out=runs/ttw_recipe
  python benchmarks/time_to_walk.py --evaluate_only --out=results/time_to_walk

Each run is `python CHECKOUT/agents/run.py --task=walk_pos_x --seed=S` with the checkout's
defaults (and --flags). With --num_steps it trains to that budget of control steps and ends on
its own (--minutes, if given, still caps it); without it, it is stopped with SIGTERM after
--minutes (default 10) of wall time from its start, so start-up counts. While it trains, every
policy.pt it writes (one per --snapshot_every seconds) is copied as OUT/LABEL_sSEED/
policy_WALLs.pt, and the run's step count at that moment (its learner.csv) goes to steps.json
beside it. Each snapshot is then evaluated deterministically by this checkout's
agents/evaluate.py (--episodes each; the last one --final_episodes), the same seeded episodes for
all. It writes OUT/curves.json and OUT/curves.png (speed, slowest episode and falls against
control steps, every run) and prints, for every run, its steps, steps/s and the machine's load,
the last snapshot's speed, slowest episode and falls, and the first snapshot that walked: mean
speed at least --speed, slowest episode at least --slowest, no falls. Then each checkout's
median steps and wall time to walk, as ratios to the first checkout's. Runs go one at a time,
on both cores.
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
flags.DEFINE_integer('num_steps', None, 'Control steps each run trains for (run.py\'s '
                     '--num_steps); default: the run\'s own, cut at --minutes.', lower_bound=1)
flags.DEFINE_float('minutes', None, 'Wall time each run gets (default 10 without --num_steps, '
                   'no limit with it).', lower_bound=0.1)
flags.DEFINE_string('flags', '', 'More flags for every run.py, as a shell would split them, '
                    'e.g. "--num_envs=256 --learner=num_epochs=5,rollout_length=16".')
flags.DEFINE_integer('snapshot_every', 30, 'Seconds between policy snapshots (the runs\' '
                     '--checkpoint_interval).', lower_bound=1)
flags.DEFINE_integer('episodes', 5, 'Deterministic episodes per snapshot.', lower_bound=1)
flags.DEFINE_integer('final_episodes', 20, 'Deterministic episodes for a run\'s last snapshot.',
                     lower_bound=1)
flags.DEFINE_float('speed', 2.5, 'Mean speed (m/s) that counts as walking, with no falls.')
flags.DEFINE_float('slowest', 0.0, 'Speed (m/s) that the slowest episode must reach as well.')
flags.DEFINE_string('out', 'results/time_to_walk', 'Folder of the snapshots, curves.json/.png.')
flags.DEFINE_bool('evaluate_only', False, 'Only evaluate and plot the snapshots already in --out.')
FLAGS = flags.FLAGS

_SNAPSHOT = re.compile(r'policy_(\d+)s\.pt$')
_REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _last_update(workdir):
  """{'steps', 'wall_seconds'} of the run's last learner update (its learner.csv), or {}."""
  try:
    with open(os.path.join(workdir, 'learner.csv')) as f:
      header, last = f.readline().strip().split(','), None
      for line in f:
        last = line
    if last is None:
      return {}
    row = dict(zip(header, last.strip().split(',')))
    return {'steps': int(float(row['steps'])), 'wall_seconds': float(row['wall_seconds'])}
  except (OSError, ValueError, KeyError):
    return {}


def _write_json(path, value):
  with open(path + '.tmp', 'w') as f:
    json.dump(value, f, indent=1)
  os.replace(path + '.tmp', path)


def _read_json(path):
  try:
    with open(path) as f:
      return json.load(f)
  except (OSError, ValueError):
    return {}


def train(checkout, seed, folder):
  """Runs run.py to --num_steps or for --minutes, copying each policy.pt it writes into
  `folder`, with the run's steps at that moment in folder/steps.json."""
  os.makedirs(folder, exist_ok=True)
  workdir = os.path.join(folder, 'run')
  budget = [] if FLAGS.num_steps is None else [f'--num_steps={FLAGS.num_steps}']
  command = [sys.executable, os.path.join(checkout, 'agents', 'run.py'), '--task=walk_pos_x',
             f'--seed={seed}', f'--workdir={workdir}', '--eval_episodes=0',
             f'--checkpoint_interval={FLAGS.snapshot_every}'] + budget + shlex.split(FLAGS.flags)
  minutes = FLAGS.minutes or (None if FLAGS.num_steps else 10.0)
  steps_path = os.path.join(folder, 'steps.json')
  steps = _read_json(steps_path)
  with open(os.path.join(folder, 'run.log'), 'w') as log:
    started = time.time()
    process = subprocess.Popen(command, cwd=checkout, stdout=log, stderr=subprocess.STDOUT)
    policy, seen = os.path.join(workdir, 'policy.pt'), None
    deadline = None if minutes is None else started + 60 * minutes
    while True:
      finished = process.poll() is not None
      if not finished and deadline is not None and time.time() >= deadline:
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
        steps[os.path.basename(target)] = _last_update(workdir).get('steps')
        _write_json(steps_path, steps)
      if finished:
        break
      time.sleep(1)
  last = _last_update(workdir)
  run = {'command': ' '.join(shlex.quote(c) for c in command), 'wall_s': time.time() - started,
         'steps': last.get('steps'), 'training_s': last.get('wall_seconds'),
         'cpus': os.cpu_count(), 'load_average': os.getloadavg()[0]}
  _write_json(os.path.join(folder, 'run.json'), run)
  print(f'  {os.path.basename(folder)}: trained {run["wall_s"]:.0f} s, {run["steps"] or 0:,} '
        f'steps ({_rate(run)}), load average {run["load_average"]:.2f}', flush=True)


def _rate(run):
  """The run's steps/s over its training, as text."""
  if not run.get('steps') or not run.get('training_s'):
    return '? steps/s'
  return f'{run["steps"] / run["training_s"] / 1000:.1f}k steps/s'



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
    steps = _read_json(os.path.join(folder, 'steps.json'))
    rows = []
    for number, name in enumerate(snapshots):
      episodes = FLAGS.final_episodes if number == len(snapshots) - 1 else FLAGS.episodes
      key = f'{os.path.basename(folder)}/{name}/{episodes}'
      if key not in cache:
        metrics = evaluate(os.path.join(folder, name), episodes)
        cache[key] = {'wall_s': int(_SNAPSHOT.match(name).group(1)), 'episodes': episodes,
                      'speed': metrics['mean_speed'], 'slowest': metrics.get('slowest_speed'),
                      'drift': metrics['mean_drift'], 'fall_rate': metrics['fall_rate']}
      rows.append(dict(cache[key], steps=steps.get(name)))
    curves[os.path.basename(folder)] = rows
  return curves


def walks(row):
  """Whether a snapshot walks: --speed on average, --slowest in every episode, no falls."""
  slowest = row.get('slowest')
  return (row['speed'] >= FLAGS.speed and row['fall_rate'] == 0 and
          (not FLAGS.slowest or (slowest is not None and slowest >= FLAGS.slowest)))


def first_walking(rows):
  """The first snapshot that walks, or None."""
  return next((row for row in rows if walks(row)), None)


def _x(rows):
  """Each snapshot's control steps (millions) where every one is known, else its minutes."""
  if all(row.get('steps') is not None for row in rows):
    return [row['steps'] / 1e6 for row in rows], 'control steps (M)'
  return [row['wall_s'] / 60 for row in rows], 'wall time since run.py started (min)'


def plot(curves, path):
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use('Agg')
  from matplotlib import pyplot as plt  # pylint: disable=g-import-not-at-top
  figure, (speed_axis, fall_axis) = plt.subplots(1, 2, figsize=(11, 4))
  labels = sorted({run.rsplit('_s', 1)[0] for run in curves})
  colours = dict(zip(labels, plt.rcParams['axes.prop_cycle'].by_key()['color']))
  x_label = None
  for run, rows in curves.items():
    label = run.rsplit('_s', 1)[0]
    x, x_label = _x(rows)
    speed_axis.plot(x, [row['speed'] for row in rows], color=colours[label], alpha=0.8,
                    label=run)
    slowest = [row.get('slowest') for row in rows]
    if all(v is not None for v in slowest):
      speed_axis.plot(x, slowest, color=colours[label], alpha=0.35, linestyle='--')
    fall_axis.plot(x, [100 * row['fall_rate'] for row in rows], color=colours[label],
                   alpha=0.8, label=run)
  speed_axis.axhline(FLAGS.speed, color='grey', linestyle=':')
  if FLAGS.num_steps and x_label and x_label.startswith('control'):
    speed_axis.axvline(FLAGS.num_steps / 1e6, color='grey', linestyle=':')
  speed_axis.set(xlabel=x_label, ylabel='speed along +x (m/s)',
                 title='walk_pos_x: deterministic speed (dashed: slowest episode)')
  fall_axis.set(xlabel=x_label, ylabel='falls (% of episodes)',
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
    budget = (f'{FLAGS.num_steps:,} steps' if FLAGS.num_steps else
              f'{FLAGS.minutes or 10:g} min')
    print(f'walk_pos_x, {budget} a run, seeds {",".join(FLAGS.seeds)}, '
          f'{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}', flush=True)
    for seed in FLAGS.seeds:  # Checkouts alternate, so both meet the same machine load.
      for checkout, label in zip(checkouts, labels):
        train(checkout, seed, os.path.join(out, f'{label}_s{seed}'))
  cache_path = os.path.join(out, 'curves.json')
  cache = _read_json(cache_path).get('snapshots', {})
  curves = evaluate_all(out, cache)
  runs = {os.path.basename(folder): _read_json(os.path.join(folder, 'run.json'))
          for folder in glob.glob(os.path.join(out, '*_s*'))}
  _write_json(cache_path, {'speed': FLAGS.speed, 'slowest': FLAGS.slowest, 'curves': curves,
                           'runs': runs, 'snapshots': cache})
  plot(curves, os.path.join(out, 'curves.png'))

  walking = f'first walking ({FLAGS.speed:g} m/s, slowest {FLAGS.slowest:g}, no falls)'
  print(f'{"run":24} {"steps":>10} {"rate":>14} {"load":>5} {"speed":>6} {"slowest":>7} '
        f'{"falls":>6}  {walking}')
  steps_to_walk, seconds_to_walk = {}, {}
  for run, rows in curves.items():
    last, first, facts = rows[-1], first_walking(rows), runs.get(run, {})
    label = run.rsplit('_s', 1)[0]
    steps_to_walk.setdefault(label, []).append(
        np.inf if first is None or first.get('steps') is None else first['steps'])
    seconds_to_walk.setdefault(label, []).append(np.inf if first is None else first['wall_s'])
    slowest = '-' if last.get('slowest') is None else f'{last["slowest"]:.2f}'
    load = facts.get('load_average')
    when = ('never' if first is None else
            f'{(first.get("steps") or 0) / 1e6:.2f}M steps, {first["wall_s"]} s')
    print(f'{run:24} {facts.get("steps") or last.get("steps") or 0:>10,} {_rate(facts):>14} '
          f'{"-" if load is None else format(load, ".2f"):>5} {last["speed"]:6.2f} {slowest:>7} '
          f'{100 * last["fall_rate"]:5.0f}%  {when}')
  for name, values in (('steps', steps_to_walk), ('wall time', seconds_to_walk)):
    medians = {label: float(np.median(v)) for label, v in values.items()}
    baseline = medians.get(labels[0])
    for label, median in medians.items():
      ratio = ('' if not baseline or not np.isfinite(baseline) or not np.isfinite(median)
               else f'  ({median / baseline:.2f}x)')
      text = ('never' if not np.isfinite(median) else
              f'{median / 1e6:.2f}M' if name == 'steps' else f'{median:.0f} s')
      print(f'median {name} to walk, {label}: {text}{ratio}')


if __name__ == '__main__':
  app.run(main)
