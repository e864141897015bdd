r"""Compares the generalising controllers on goto, held-out goals, a moving goal and 24 headings.

  python agents/compare.py [--methods=steer,selector,flat,flat_walk,flat_walk_9M,block_alternate]
      [--pretrained=agents/pretrained] [--episodes=100] [--seed=0] [--out=results]
      [--workers=2] [--video=true] [--reuse]

Every method runs the same seeded episodes. Rows (each at least --episodes episodes):
  train     goto as trained: goals 1-8 m away in any direction, 15 s.
  far       goals 8-12 m away, 20 s (held out: farther than any training goal).
  compass   goals 5 m away at the 8 compass and diagonal directions, 15 s.
  moving    the goal jumps twice, at 10 s and 20 s, to a new point 1-8 m from the ant; 30 s.
            Success is being within the radius of the last goal at the end.
  headings  walk along each of 24 headings (every 15 degrees) for 10 s, driven by a goal kept
            5 m ahead of the ant along the heading; speed along it and the angular error of the
            mean velocity.
It writes OUT/compare.json, OUT/compare.md (the table it prints) and PNG plots: trajectories to a
fan of goals, success against goal distance and, from the training runs' logs, learning curves.
With --video it renders the best controller walking to a sequence of goals (OUT/goto_best.mp4).
"""

import csv
import json
import math
import multiprocessing as mp
import os
import sys
import time

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault('MUJOCO_GL', 'egl')

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np

import locogen_suite
from agents import evaluate
from agents import files
from agents import policies
from agents import video

PRETRAINED = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'pretrained')
METHODS = {  # name: (policy file in --pretrained, training log for the learning curves)
    'steer': ('goto_steer.pt', None),
    'selector': ('goto_selector.pt', 'runs/goto_selector_s0/episodes.csv'),
    'flat': ('goto_flat.pt', 'runs/goto_flat_s0/episodes.csv'),
    'flat_walk': ('walk_flat.pt', 'runs/walk_flat_s0/episodes.csv'),
    # The same run continued to 9M control steps (more than the selector's budget).
    'flat_walk_9M': ('walk_flat_9M.pt', None),
    'block_alternate': ('goto_block_alternate.pt',
                        'runs/goto_block_alternate_s0/block_alternate.csv'),
}
ROWS = ('train', 'far', 'compass', 'moving', 'headings')
HEADINGS = np.radians(np.arange(0, 360, 15))
COMPASS = np.radians(np.arange(0, 360, 45))
_JUMPS = (200, 400)  # Steps (10 s and 20 s) at which the moving goal jumps.
_CARROT = 5.0  # Metres ahead of the ant that the heading rows keep the goal.


def _random_goal_near(xy, random):
  angle, distance = random.uniform(-np.pi, np.pi), random.uniform(1.0, 8.0)
  return xy + distance * np.array([np.cos(angle), np.sin(angle)])


def _jumps(seed):
  """Moves the goal at each of _JUMPS to a new point 1-8 m from the ant. Every episode draws
  from its own seed (a list, apart from the tasks' integer seeds), so the jumps are the same for
  every method even when one falls early."""
  random = np.random.RandomState(seed)
  offsets = [_random_goal_near(np.zeros(2), random) for _ in _JUMPS]

  def jump(env, step):
    if step in _JUMPS:
      env.physics.set_goal_position(env.physics.torso_position()[:2] +
                                    offsets[_JUMPS.index(step)])
  return jump


def _carrot(heading):
  direction = np.array([np.cos(heading), np.sin(heading)])

  def before_step(env, unused_step):
    env.physics.set_goal_position(env.physics.torso_position()[:2] + _CARROT * direction)
  return before_step


def episodes_of(row, episodes, seed):
  """[(task kwargs, before_step or None, label)] for `row`, the same for every method."""
  if row == 'train':
    return [({}, None, None)] * episodes
  if row == 'far':
    return [(dict(goal_distance=(8.0, 12.0), time_limit=20.0), None, None)] * episodes
  if row == 'compass':
    per = math.ceil(episodes / len(COMPASS))
    return [(dict(goal=(5 * math.cos(a), 5 * math.sin(a))), None, float(a))
            for a in COMPASS for _ in range(per)]
  if row == 'moving':
    return [(dict(time_limit=30.0), _jumps([seed, i, 1]), None) for i in range(episodes)]
  if row == 'headings':
    per = math.ceil(episodes / len(HEADINGS))
    return [(dict(time_limit=10.0, goal=(_CARROT * math.cos(h), _CARROT * math.sin(h))),
             _carrot(h), float(h)) for h in HEADINGS for _ in range(per)]
  raise ValueError(f'Unknown row {row!r}; rows: {list(ROWS)}.')


def heading_error(path, heading):
  """Angle (radians) between the mean velocity (start to end of `path`) and `heading`."""
  dx, dy = np.asarray(path[-1]) - np.asarray(path[0])
  return abs((math.atan2(dy, dx) - heading + math.pi) % (2 * math.pi) - math.pi)


def _load(policy_path):
  import torch  # pylint: disable=g-import-not-at-top
  torch.set_num_threads(1)  # Small networks: extra threads only contend with the other workers.
  return policies.load_policy(policy_path)


def run_row(policy_path, row, episodes, seed):
  """Runs one method on one row; returns (summary metrics, per-episode records)."""
  policy = _load(policy_path)
  records, envs = [], {}
  for kwargs, before_step, label in episodes_of(row, episodes, seed):
    # One environment per distinct set of arguments, seeded in order of first use: its episodes
    # (starts and goals) are the same for every method, and the model is compiled once.
    key = repr(sorted(kwargs.items()))
    if key not in envs:
      envs[key] = locogen_suite.load('locogen_ant', 'goto',
                                     task_kwargs=dict(kwargs, random=seed + len(envs)))
    result = evaluate.run_episode(policy, envs[key], before_step=before_step)
    result['label'] = label
    if row == 'moving':  # Time to reach and efficiency of the last leg, after the last jump.
      if len(result['distances']) > _JUMPS[-1] + 1:
        leg = evaluate.goal_metrics(result['path'][_JUMPS[-1]:],
                                    result['distances'][_JUMPS[-1]:], 0.5, 0.05)
      else:  # It fell before the last jump.
        leg = {'time_to_reach': None, 'path_efficiency': 0.0}
      result.update(time_to_reach=leg['time_to_reach'], path_efficiency=leg['path_efficiency'])
    if row == 'headings':
      result['heading_error'] = heading_error(result['path'], label)
    records.append(result)
  for env in envs.values():
    env.close()
  metrics = evaluate.summarize(records)
  if row == 'headings':
    metrics['mean_heading_error_deg'] = float(np.degrees(np.mean(
        [r['heading_error'] for r in records])))
    by_heading = {h: [r for r in records if r['label'] == h] for h in HEADINGS}
    speed = {h: float(np.mean([r['speed'] for r in rs])) for h, rs in by_heading.items()}
    error = {h: float(np.degrees(np.mean([r['heading_error'] for r in rs])))
             for h, rs in by_heading.items()}
    trained = [h for h in HEADINGS if round(np.degrees(h)) % 90 == 0]  # The primitives' own.
    between = [h for h in HEADINGS if h not in trained]
    metrics.update(
        worst_heading_speed=min(speed.values()),
        speed_at_primitive_headings=float(np.mean([speed[h] for h in trained])),
        speed_between_primitive_headings=float(np.mean([speed[h] for h in between])),
        error_deg_at_primitive_headings=float(np.mean([error[h] for h in trained])),
        error_deg_between_primitive_headings=float(np.mean([error[h] for h in between])),
        speed_by_heading_deg={int(round(np.degrees(h))): v for h, v in speed.items()},
        error_deg_by_heading_deg={int(round(np.degrees(h))): v for h, v in error.items()})
  keep = ('label', 'success', 'final_distance', 'start_distance', 'fell', 'speed',
          'heading_error')
  paths = [r['path'][::5].round(3).tolist() for r in records]
  return metrics, [dict({k: r[k] for k in keep if k in r}, path=p)
                   for r, p in zip(records, paths)]


def runtime_cost(policy_path, calls=2000):
  """Mean wall time (microseconds) of one `policy(time_step)` call on goto observations."""
  policy = _load(policy_path)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  timestep = env.reset()
  timesteps = []
  for _ in range(200):
    timesteps.append(timestep)
    timestep = env.step(np.zeros(8))
  env.close()
  timesteps = [t._replace(step_type=timesteps[1].step_type) for t in timesteps]  # MID steps.
  start = time.perf_counter()
  for i in range(calls):
    policy(timesteps[i % len(timesteps)])
  return 1e6 * (time.perf_counter() - start) / calls


def stacking_costs(primitive_paths, calls=2000):
  """Microseconds per step of evaluating 1 and all K primitives as stacked numpy weights."""
  loaded = {task: _load(path) for task, path in primitive_paths.items()}
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  observation = env.reset().observation
  env.close()
  costs = {}
  for label, chosen in (('1 primitive, stacked', dict(list(loaded.items())[:1])),
                        (f'{len(loaded)} primitives, stacked', loaded)):
    stacked = policies.stack(chosen)
    start = time.perf_counter()
    for _ in range(calls):
      stacked.actions(observation)
    costs[label] = 1e6 * (time.perf_counter() - start) / calls
  return costs


def _job(args):
  method, path, row, episodes, seed = args
  metrics, records = run_row(path, row, episodes, seed)
  return method, row, metrics, records


# --- Report ------------------------------------------------------------------------------

def _fmt(value, spec='.2f'):
  return '-' if value is None or (isinstance(value, float) and math.isnan(value)) else \
      format(value, spec)


def table(results, costs):
  """The markdown table of every method's rows."""
  lines = ['| method | train success | train final dist (m) | train time to reach (s) | '
           'train path eff. | far success | compass success | moving success | fall rate (all '
           'goto rows) | heading speed (m/s) | heading error (deg) | cost (us/step) |',
           '|' + '---|' * 12]
  for method, rows in results.items():
    goto = [rows[r] for r in ('train', 'far', 'compass', 'moving') if r in rows]
    falls = (sum(m['fall_rate'] * m['episodes'] for m in goto) / sum(m['episodes'] for m in goto)
             if goto else None)
    get = lambda row, key: rows.get(row, {}).get(key)
    lines.append('| ' + ' | '.join([
        method, _fmt(get('train', 'success_rate'), '.0%'),
        _fmt(get('train', 'mean_final_distance')), _fmt(get('train', 'mean_time_to_reach')),
        _fmt(get('train', 'mean_path_efficiency')), _fmt(get('far', 'success_rate'), '.0%'),
        _fmt(get('compass', 'success_rate'), '.0%'), _fmt(get('moving', 'success_rate'), '.0%'),
        _fmt(falls, '.1%'), _fmt(get('headings', 'mean_speed')),
        _fmt(get('headings', 'mean_heading_error_deg'), '.1f'),
        _fmt(costs.get(method), '.0f')]) + ' |')
  return '\n'.join(lines)


def plot_trajectories(records, out):
  """Top-down paths of every method to the compass goals."""
  plt = _pyplot()
  methods = [m for m in records if 'compass' in records[m]]
  fig, axes = plt.subplots(1, len(methods), figsize=(3.6 * len(methods), 3.8), squeeze=False)
  for ax, method in zip(axes[0], methods):
    seen = set()
    for record in records[method]['compass']:
      if record['label'] in seen:  # One episode per direction keeps the fan readable.
        continue
      seen.add(record['label'])
      path = np.asarray(record['path'])
      ax.plot(path[:, 0], path[:, 1], lw=1.2, color='tab:red' if record['fell'] else
              ('tab:green' if record['success'] else 'tab:orange'))
      goal = 5 * np.array([math.cos(record['label']), math.sin(record['label'])])
      ax.add_patch(plt.Circle(goal, 0.5, fill=False, color='k', lw=0.8))
    ax.plot(0, 0, 'k+')
    ax.set(title=method, xlim=(-7, 7), ylim=(-7, 7), aspect='equal', xlabel='x (m)')
  axes[0][0].set_ylabel('y (m)')
  fig.suptitle('Paths to goals 5 m away (green: success, orange: missed, red: fell)')
  fig.tight_layout()
  _save_figure(fig, os.path.join(out, 'trajectories.png'))


def plot_success_by_distance(records, out):
  plt = _pyplot()
  edges = np.arange(0, 13, 1.0)
  fig, ax = plt.subplots(figsize=(6, 4))
  for method, rows in records.items():
    episodes = rows.get('train', []) + rows.get('far', [])
    if not episodes:
      continue
    distance = np.array([e['start_distance'] for e in episodes])
    success = np.array([e['success'] for e in episodes], float)
    bins = np.digitize(distance, edges) - 1
    centres, rates = [], []
    for b in range(len(edges) - 1):
      if (bins == b).sum() >= 3:
        centres.append(edges[b] + 0.5)
        rates.append(success[bins == b].mean())
    ax.plot(centres, rates, 'o-', label=method)
  ax.axvline(8, color='grey', ls=':', lw=1)
  ax.text(8.1, 0.05, 'held out ->', color='grey')
  ax.set(xlabel='initial distance to goal (m)', ylabel='success rate', ylim=(-0.03, 1.03))
  ax.legend()
  fig.tight_layout()
  _save_figure(fig, os.path.join(out, 'success_by_distance.png'))


def plot_headings(results, out):
  """Speed along each of the 24 headings, per method, on polar axes."""
  plt = _pyplot()
  fig = plt.figure(figsize=(5.5, 5))
  ax = fig.add_subplot(projection='polar')
  for method, rows in results.items():
    speeds = rows.get('headings', {}).get('speed_by_heading_deg')
    if not speeds:
      continue
    angles = np.radians([float(a) for a in speeds] + [float(next(iter(speeds)))])
    values = list(speeds.values()) + [next(iter(speeds.values()))]
    ax.plot(angles, np.maximum(values, 0), 'o-', ms=3, label=method)
  ax.set_title('Speed along each heading (m/s)\nthe primitives walk at 0, 90, 180 and 270 deg',
               fontsize=10)
  ax.legend(loc='lower left', bbox_to_anchor=(-0.15, -0.15), fontsize=8)
  fig.tight_layout()
  _save_figure(fig, os.path.join(out, 'heading_speed.png'))


def plot_learning_curves(out):
  """Episode return (per control step) against control steps, from the runs' CSV logs."""
  plt = _pyplot()
  fig, axes = plt.subplots(1, 2, figsize=(11, 4))
  ax = axes[0]
  plotted = []
  for method, (_, log) in METHODS.items():
    if log is None or not os.path.exists(log) or not log.endswith('episodes.csv'):
      continue
    with open(log) as f:
      rows = list(csv.DictReader(f))
    steps = np.array([float(r['steps']) for r in rows])
    per_step = np.array([float(r['episode_return']) / max(float(r['episode_length']), 1)
                         for r in rows])
    window = max(1, len(rows) // 100)
    smooth = np.convolve(per_step, np.ones(window) / window, mode='valid')
    ax.plot(steps[window - 1:], smooth, label=method + (' (walk task)' if 'walk' in method
                                                         else ''))
    plotted.append(method)
  ax.set(xlabel='control steps', ylabel='mean reward per step (goto and walk rewards)',
         ylim=(0, 1), title='Training episodes')
  ax.legend()
  log = METHODS['block_alternate'][1]
  if os.path.exists(log):  # Block-alternate: the primitives' speed per cycle, and pi's fit.
    with open(log) as f:
      rows = [r for r in csv.DictReader(f)]
    cycles = sorted({int(r['cycle']) for r in rows})
    speed = [np.mean([float(r['speed']) for r in rows if int(r['cycle']) == c and
                      r['speed'] not in ('', 'nan')] or [np.nan]) for c in cycles]
    loss = [float(r['regression_loss']) for r in rows if r['regression_loss'] not in ('', 'nan')]
    axes[1].plot(cycles[1:], speed[1:], 'o-', label='primitives\' speed (m/s)')
    axes[1].plot(cycles[:len(loss)], loss, 's--', label='regression loss (MSE)')
    axes[1].set(xlabel='cycle (0: warm start)', title='block_alternate')
    axes[1].legend()
    plotted.append('block_alternate')
  fig.tight_layout()
  _save_figure(fig, os.path.join(out, 'learning_curves.png'))
  return plotted


def _pyplot():
  """matplotlib's pyplot on the file-only Agg back end (the 'plots' extra)."""
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use('Agg')
  from matplotlib import pyplot  # pylint: disable=g-import-not-at-top
  return pyplot


def _save_figure(fig, path):
  plt = _pyplot()
  with files.atomic_path(path) as temporary:
    fig.savefig(temporary, dpi=110, format='png')
  plt.close(fig)


def record_video(policy_path, path, seed=0):
  """The controller walking to three goals in turn (the moving-goal row's first episode)."""
  policy = _load(policy_path)
  [(kwargs, jump, _)] = episodes_of('moving', 1, seed)
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs=dict(kwargs, random=seed))
  recorder = video.Recorder(camera='top', height=240, width=240)
  evaluate.run_episode(policy, env, recorder=recorder, before_step=jump)
  env.close()
  recorder.frames = recorder.frames[::2]  # 10 frames/s is plenty and halves the file.
  recorder.save(path, fps=10)


FLAGS = flags.FLAGS


def _method_file(method, suffix='.json'):
  return os.path.join(FLAGS.out, 'methods', method + suffix)


def _plot_records(records):
  """What the plots need of each episode: compass paths, and start distance and success."""
  keep = {'compass': ('label', 'success', 'fell', 'path'),
          'train': ('start_distance', 'success'), 'far': ('start_distance', 'success')}
  return {row: [{k: r[k] for k in keys} for r in records.get(row, [])]
          for row, keys in keep.items()}


def _save_method(method, path, digest, rows, records, cost=None):
  """One file per controller: its rows, to keep beside its policy file, and what --reuse needs."""
  summary = {'method': method, 'policy': path, 'policy_sha256': digest, 'seed': FLAGS.seed,
             'episodes_per_row': FLAGS.episodes, 'rows': rows, 'cost_us_per_step': cost}
  files.write_text(_method_file(method, '.records.json'),
                   json.dumps(dict(summary, plot_records=_plot_records(records))) + '\n')
  files.write_text(_method_file(method), json.dumps(summary, indent=2) + '\n')


def _saved_method(method, digest):
  """The saved results of `method` if they are for this policy file, seed and episode count."""
  try:
    with open(_method_file(method, '.records.json')) as f:
      saved = json.load(f)
  except (OSError, ValueError):
    return None
  same = (saved.get('policy_sha256') == digest and saved.get('seed') == FLAGS.seed and
          saved.get('episodes_per_row') == FLAGS.episodes and set(saved['rows']) == set(ROWS))
  return saved if same else None


def main(argv):
  del argv
  methods = FLAGS.methods or list(METHODS)
  unknown = [m for m in methods if m not in METHODS]
  if unknown:
    sys.exit(f'error: unknown methods {unknown}; valid methods: {list(METHODS)}.')
  paths = {m: os.path.join(FLAGS.pretrained, METHODS[m][0]) for m in methods}
  missing = [p for p in paths.values() if not os.path.isfile(p)]
  if missing:
    sys.exit(f'error: missing policy files {missing}; train them with agents/run.py '
             '--task=goto --agent=METHOD (README, "Generalising") or choose --methods.')
  results = {m: {} for m in methods}
  records = {m: {} for m in methods}
  digests = {m: policies.sha256(paths[m]) for m in methods}
  if FLAGS.reuse:
    for method in methods:
      saved = _saved_method(method, digests[method])
      if saved is not None:
        results[method], records[method] = saved['rows'], saved['plot_records']
        print(f'{method}: reusing {_method_file(method)}')
  jobs = [(m, paths[m], row, FLAGS.episodes, FLAGS.seed) for m in methods for row in ROWS
          if row not in results[m]]
  started = time.time()
  context = mp.get_context('spawn')
  with context.Pool(FLAGS.workers) as pool:
    for done, (method, row, metrics, recs) in enumerate(pool.imap_unordered(_job, jobs), 1):
      results[method][row] = metrics
      records[method][row] = recs
      print(f'[{done}/{len(jobs)}] {method:>16} {row:<9} success '
            f'{_fmt(metrics.get("success_rate"), ".0%")}  falls {metrics["fall_rate"]:.0%}  '
            f'({time.time() - started:.0f} s)', flush=True)
      if len(results[method]) == len(ROWS):  # Saved at once: a killed run keeps it.
        _save_method(method, paths[method], digests[method], results[method], records[method])
  costs = {m: runtime_cost(paths[m]) for m in methods}
  reference = os.path.join(FLAGS.pretrained, 'walk_pos_x.pt')
  extra = {}
  if os.path.isfile(reference):
    extra['1 primitive, torch (load_policy)'] = runtime_cost(reference)
    try:
      extra.update(stacking_costs(policies.primitive_paths(FLAGS.pretrained)))
    except ValueError:
      pass
  markdown = table(results, costs)
  if extra:
    markdown += '\n\nRuntime cost per control step for reference: ' + '; '.join(
        f'{label} {cost:.0f} us' for label, cost in extra.items()) + '.'
  costs.update(extra)
  print(markdown)
  os.makedirs(FLAGS.out, exist_ok=True)
  files.write_text(os.path.join(FLAGS.out, 'compare.md'), markdown + '\n')
  files.write_text(os.path.join(FLAGS.out, 'compare.json'), json.dumps(
      {'seed': FLAGS.seed, 'episodes_per_row': FLAGS.episodes, 'results': results,
       'cost_us_per_step': costs, 'policies': paths}, indent=2) + '\n')
  for method in methods:
    _save_method(method, paths[method], digests[method], results[method], records[method],
                 costs[method])
  plot_trajectories(records, FLAGS.out)
  plot_success_by_distance(records, FLAGS.out)
  plot_headings(results, FLAGS.out)
  plot_learning_curves(FLAGS.out)
  if FLAGS.video:
    best = max(methods, key=lambda m: (results[m]['train'].get('success_rate', 0),
                                       -results[m]['train']['fall_rate']))
    record_video(paths[best], os.path.join(FLAGS.out, 'goto_best.mp4'), FLAGS.seed)
    print(f'video of {best}: {os.path.join(FLAGS.out, "goto_best.mp4")}')


if __name__ == '__main__':
  flags.DEFINE_list('methods', None, f'Methods to compare (default all: {list(METHODS)}).')
  flags.DEFINE_string('pretrained', PRETRAINED, 'Folder of the policy files.')
  flags.DEFINE_integer('episodes', 100, 'Episodes per row (at least).', lower_bound=1)
  flags.DEFINE_integer('seed', 0, 'Seed of the episodes.')
  flags.DEFINE_string('out', 'results', 'Folder for the table, JSON and plots.')
  flags.DEFINE_integer('workers', min(2, os.cpu_count() or 1), 'Processes.', lower_bound=1)
  flags.DEFINE_bool('video', True, 'Render the best controller to OUT/goto_best.mp4.')
  flags.DEFINE_bool('reuse', False, 'Reuse OUT/methods/METHOD.json where it was made with the '
                    'same policy file (by SHA-256), seed and episode count.')
  app.run(main)
