"""Runs controllers on the protocols' episodes, keeps per-method results, and makes the table."""

import json
import math
import os
import time

import dm_env
import numpy as np

from agents import episode
from agents.comparison import controllers
from agents.comparison import protocols
from agents.policies import primitives
from agents.utils import files
from agents.utils import repository
import locogen_suite

# The goto rows, over which the fall rate is counted.
GOTO_ROWS = tuple(p.name for p in protocols.PROTOCOLS if p.goto_rows)
STAND_TIME = 2.0  # Seconds within which the stand row asks the ant to be still.


def load(policy_path):
  return controllers.FileController(policy_path).load()


def as_controller(source):
  """A FileController for a path; controllers pass through."""
  return controllers.FileController(source) if isinstance(source, str) else source


def _goto(domain, kwargs, task='goto'):
  return locogen_suite.load(domain, task, task_kwargs=kwargs)


def run_row(controller, row, episodes, seed, domain='locogen_ant'):
  """Runs one controller (a policy path or a `controllers` object) on one protocol (a row's
  name, or a `protocols.Protocol`); returns (summary metrics, per-episode records)."""
  controller = as_controller(controller)
  loaded = controller.load()
  protocol = protocols.get(row)
  probe = _goto(domain, {}, protocol.task)
  radius, timestep = probe.task.goal_radius, probe.control_timestep()
  probe.close()
  records, envs = [], {}
  for kwargs, before_step, label in protocols.episodes_of(row, episodes, seed, timestep):
    # One environment per distinct set of arguments, seeded in order of first use: its episodes
    # (starts and goals) are the same for every method, and the model is compiled once.
    key = repr(sorted(kwargs.items()))
    if key not in envs:
      envs[key] = _goto(domain, dict(kwargs, random=seed + len(envs)), protocol.task)
    policy = controller.policy_for(envs[key], loaded)
    try:
      result = episode.run_episode(policy, envs[key], episode.evaluation_observers(envs[key]),
                                   before_step=before_step)
    finally:
      if policy is not loaded and hasattr(policy, 'close'):
        policy.close()  # A planner's rollout threads.
    result['label'] = label
    if protocol.jumps:  # Time to reach and efficiency of the last leg, after the last jump.
      last = int(round(protocol.jumps[-1] / timestep))
      if len(result['distances']) > last + 1:
        leg = episode.goal_metrics(result['path'][last:], result['distances'][last:], radius,
                                   timestep)
      else:  # It fell before the last jump.
        leg = {'time_to_reach': None, 'path_efficiency': 0.0}
      result.update(time_to_reach=leg['time_to_reach'], path_efficiency=leg['path_efficiency'])
    if protocol.change_at is not None:
      result.update(protocols.change_metrics(result['path'], protocol, label, timestep))
    elif protocol.carrot:
      result['heading_error'] = protocols.heading_error(result['path'], label)
    records.append(result)
  for env in envs.values():
    env.close()
  metrics = episode.summarize(records)
  if protocol.turns:
    metrics.update(_turn_metrics(records))
  elif protocol.stop:
    metrics.update(_stand_metrics(records))
  elif protocol.carrot:
    metrics.update(_heading_metrics(records, protocol.directions))
  keep = ('label', 'success', 'final_distance', 'start_distance', 'fell', 'speed',
          'heading_error', 'speed_before', 'recovery_time', 'stop_time', 'final_speed')
  paths = [r['path'][::5].round(3).tolist() for r in records]
  return metrics, [dict({k: r[k] for k in keep if k in r}, path=p)
                   for r, p in zip(records, paths)]


def _heading_metrics(records, headings):
  """Speed and error per heading, and at and between the primitives' own headings."""
  by_heading = {h: [r for r in records if r['label'] == h] for h in headings}
  speed = {h: float(np.mean([r['speed'] for r in rs])) for h, rs in by_heading.items()}
  error = {h: float(np.degrees(np.mean([r['heading_error'] for r in rs])))
           for h, rs in by_heading.items()}
  own = [math.atan2(math.sin(h), math.cos(h)) for h in locogen_suite.HEADINGS.values()]
  trained = [h for h in headings
             if min(abs(math.remainder(h - o, 2 * math.pi)) for o in own) < 1e-6]
  between = [h for h in headings if h not in trained]
  return dict(
      mean_heading_error_deg=float(np.degrees(np.mean([r['heading_error'] for r in records]))),
      worst_heading_speed=min(speed.values()),
      speed_at_primitive_headings=float(np.mean([speed[h] for h in trained])),
      speed_between_primitive_headings=float(np.mean([speed[h] for h in between])),
      error_deg_at_primitive_headings=float(np.mean([error[h] for h in trained])),
      error_deg_between_primitive_headings=float(np.mean([error[h] for h in between])),
      speed_by_heading_deg={int(round(np.degrees(h))): v for h, v in speed.items()},
      error_deg_by_heading_deg={int(round(np.degrees(h))): v for h, v in error.items()})


def _turn_metrics(records):
  """The share of turns after which the speed along the new heading came back to 90 %, and how
  long that took (mean and worst, over those)."""
  times = [r['recovery_time'] for r in records if r['recovery_time'] is not None]
  return dict(recovery_rate=len(times) / len(records),
              mean_recovery_time=float(np.mean(times)) if times else None,
              max_recovery_time=float(np.max(times)) if times else None,
              mean_speed_before=float(np.mean([r['speed_before'] for r in records
                                               if r['speed_before'] is not None] or [np.nan])))


def _stand_metrics(records):
  """The share of episodes still (<= 0.05 m/s) within STAND_TIME of the stop and not fallen."""
  still = [not r['fell'] and r['stop_time'] is not None and r['stop_time'] <= STAND_TIME
           for r in records]
  stops = [r['stop_time'] for r in records if r['stop_time'] is not None]
  finals = [r['final_speed'] for r in records if r['final_speed'] is not None]
  return dict(stand_rate=float(np.mean(still)),
              mean_stop_time=float(np.mean(stops)) if stops else None,
              mean_final_speed=float(np.mean(finals)) if finals else None)


def job(args):
  """One (method, row) job for a process pool."""
  method, controller, row, episodes, seed, domain = args
  metrics, records = run_row(controller, row, episodes, seed, domain)
  return method, row, metrics, records


def _goto_timesteps(domain, count=200):
  """`count` MID time steps of a goto episode under the zero action."""
  env = _goto(domain, {'random': 0})
  timestep = env.reset()
  timesteps = []
  for _ in range(count):
    timesteps.append(timestep)
    timestep = env.step(np.zeros(env.action_spec().shape))
  env.close()
  return [t._replace(step_type=dm_env.StepType.MID) for t in timesteps]


def runtime_cost(controller, calls=2000, domain='locogen_ant'):
  """Mean wall time (microseconds) of one `policy(time_step)` call on goto observations.

  A network is timed on recorded time steps. A planner plans from its environment's physics, so
  it is timed over the first `calls // 20` steps of a goto episode it drives itself.
  """
  controller = as_controller(controller)
  if isinstance(controller, controllers.PlannerController):
    return _planner_cost(controller, max(1, calls // 20), domain)
  policy = controller.load()
  timesteps = _goto_timesteps(domain)
  start = time.perf_counter()
  for i in range(calls):
    policy(timesteps[i % len(timesteps)])
  return 1e6 * (time.perf_counter() - start) / calls


def _planner_cost(controller, steps, domain):
  env = _goto(domain, {'random': 0})
  policy = controller.policy_for(env)
  timestep = env.reset()
  for _ in range(steps):
    timestep = env.step(policy(timestep))
  policy.close()
  env.close()
  return 1e6 * policy.policy_seconds / policy.steps


def stacking_costs(primitive_paths, calls=2000, domain='locogen_ant'):
  """Microseconds per step of evaluating 1 and all K primitives as stacked numpy weights."""
  loaded = {task: load(path) for task, path in primitive_paths.items()}
  observation = _goto_timesteps(domain, 1)[0].observation
  costs = {}
  for label, chosen in (('1 primitive, stacked', dict(list(loaded.items())[:1])),
                        (f'{len(loaded)} primitives, stacked', loaded)):
    stacked = primitives.StackedPrimitives.from_policies(chosen)
    start = time.perf_counter()
    for _ in range(calls):
      stacked.actions(observation)
    costs[label] = 1e6 * (time.perf_counter() - start) / calls
  return costs


def goto_fall_rate(rows):
  """The fall rate over a method's goto rows (train, far, compass, moving), or None."""
  goto = [rows[r] for r in GOTO_ROWS if r in rows]
  if not goto:
    return None
  return sum(m['fall_rate'] * m['episodes'] for m in goto) / sum(m['episodes'] for m in goto)


def best_goto_controller(results, exclude=(), margin=0.02):
  """The controller README's quickstart shows: among those whose mean success over the goto
  rows (train, far, compass, moving) is within `margin` (2 points) of the best mean, the one with
  the fewest falls over the goto rows (then the higher mean). `exclude` leaves some out (the
  planner, which is not learned); None if no controller has every goto row.

  The mean, not each row: no controller leads every row (one reaches the moving goal, another
  the far ones), so "within 2 points on every row" can leave none.
  """
  candidates = {m: rows for m, rows in results.items()
                if m not in exclude and all(r in rows for r in GOTO_ROWS)}
  if not candidates:
    return None
  mean = {m: float(np.mean([rows[r]['success_rate'] for r in GOTO_ROWS]))
          for m, rows in candidates.items()}
  best = max(mean.values())
  close = [m for m in candidates if mean[m] >= best - margin - 1e-12]
  return min(close, key=lambda m: (goto_fall_rate(candidates[m]), -mean[m]))


def fmt(value, spec='.2f'):
  return '-' if value is None or (isinstance(value, float) and math.isnan(value)) else \
      format(value, spec)


def table(results, costs, names=None):
  """The markdown table of every method's rows; `names` are the methods' displayed names."""
  names = names or {}
  lines = ['| method | train success | train final dist (m) | train time to reach (s) | '
           'train path eff. | far success | compass success | moving success | fall rate (all '
           'goto rows) | heading speed (m/s) | heading error (deg) | turn falls | turn recovery '
           '(s) | stand within 2 s | push success | push falls | cost (us/step) |',
           '|' + '---|' * 17]
  for method, rows in results.items():
    falls = goto_fall_rate(rows)
    get = lambda row, key: rows.get(row, {}).get(key)
    lines.append('| ' + ' | '.join([
        names.get(method, method), fmt(get('train', 'success_rate'), '.0%'),
        fmt(get('train', 'mean_final_distance')), fmt(get('train', 'mean_time_to_reach')),
        fmt(get('train', 'mean_path_efficiency')), fmt(get('far', 'success_rate'), '.0%'),
        fmt(get('compass', 'success_rate'), '.0%'), fmt(get('moving', 'success_rate'), '.0%'),
        fmt(falls, '.1%'), fmt(get('headings', 'mean_speed')),
        fmt(get('headings', 'mean_heading_error_deg'), '.1f'),
        fmt(get('turn', 'fall_rate'), '.1%'), fmt(get('turn', 'mean_recovery_time')),
        fmt(get('stand', 'stand_rate'), '.0%'), fmt(get('push', 'success_rate'), '.0%'),
        fmt(get('push', 'fall_rate'), '.1%'), fmt(costs.get(method), '.0f')]) + ' |')
  return '\n'.join(lines)


def terrain_table(results, costs=None, names=None):
  """The markdown table of the terrain rows (success and falls on each, and the cost), or '' if
  none ran."""
  names, costs = names or {}, costs or {}
  ran = [row for row in protocols.TERRAIN_ROWS
         if any(row in rows for rows in results.values())]
  if not ran:
    return ''
  lines = ['| method (terrain rows) | ' + ' | '.join(f'{row} success | {row} falls'
                                                    for row in ran) + ' | cost (us/step) |',
           '|' + '---|' * (2 + 2 * len(ran))]
  for method, rows in results.items():
    cells = []
    for row in ran:
      cells += [fmt(rows.get(row, {}).get('success_rate'), '.0%'),
                fmt(rows.get(row, {}).get('fall_rate'), '.1%')]
    cells.append(fmt(costs.get(method), '.0f'))
    lines.append('| ' + ' | '.join([names.get(method, method)] + cells) + ' |')
  return '\n'.join(lines)


class ResultStore:
  """One JSON per controller in OUT/methods/, to keep beside its policy file, and the records
  that `--reuse` and the plots need, valid for one policy file (by SHA-256), seed and count."""

  def __init__(self, out, seed):
    self._folder = os.path.join(out, 'methods')
    self._seed = seed

  def path(self, method, suffix='.json'):
    return os.path.join(self._folder, method + suffix)

  def save(self, method, policy_path, digest, episodes, rows, records, cost=None):
    summary = {'method': method, 'policy': repository.recorded_path(policy_path),
               'policy_sha256': digest, 'seed': self._seed, 'episodes_per_row': episodes,
               'rows': rows, 'cost_us_per_step': cost}
    files.write_text(self.path(method, '.records.json'),
                     json.dumps(dict(summary, plot_records=_plot_records(records))) + '\n')
    files.write_text(self.path(method), json.dumps(summary, indent=2) + '\n')

  def saved(self, method, digest, episodes, rows=protocols.ROWS):
    """The saved results of `method` if they are for this policy file, seed, episode count and
    `rows`."""
    try:
      with open(self.path(method, '.records.json')) as f:
        saved = json.load(f)
    except (OSError, ValueError):
      return None
    same = (saved.get('policy_sha256') == digest and saved.get('seed') == self._seed and
            saved.get('episodes_per_row') == episodes and
            set(saved['rows']) == set(rows))
    return saved if same else None


def _plot_records(records):
  """What the plots need of each episode: compass paths, and start distance and success."""
  keep = {'compass': ('label', 'success', 'fell', 'path'),
          'train': ('start_distance', 'success'), 'far': ('start_distance', 'success')}
  return {row: [{k: r[k] for k in keys} for r in records.get(row, [])]
          for row, keys in keep.items()}
