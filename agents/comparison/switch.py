r"""The switch protocol: walk with primitive i for 3 s, then hand over to primitive j.

  python -m agents.comparison.switch [--pretrained=agents/pretrained] [--episodes=10] [--seed=0]
      [--out=results] [--switch_time=3] [--duration=6] [--measure_time=2]

Every ordered pair (i, j) of the four primitives runs the same seeded episodes of the walk task
along j's heading, from its usual starts (random yaw and joint angles): i drives for the first
`switch_time` seconds, j for the rest of `duration`. The pairs with i == j never switch: they are
the reference, left out of the overall rates. Per pair it counts falls before the switch (i's
own) and after it (the takeover's), and measures j's speed along its heading over the last
`measure_time` seconds, over the episodes still up then.

It writes OUT/switch.json, OUT/switch.md (the tables it prints) and OUT/switch.png (heatmaps);
compare.py runs it too, with --switch_episodes.
"""

import itertools
import json
import os
import sys
import time

from absl import app
from absl import flags
import numpy as np

from agents import episode
from agents import policies
from agents.comparison import plots
from agents.policies import primitives
from agents.utils import files
import locogen_suite

FLAGS = flags.FLAGS


class _Handover:
  """A policy: `first` for the first `switch_steps` steps of every episode, then `second`."""

  def __init__(self, first, second, switch_steps):
    self._first, self._second, self._switch_steps = first, second, switch_steps
    self._steps = 0

  def __call__(self, timestep):
    if timestep.first():
      self._steps = 0
    policy = self._first if self._steps < self._switch_steps else self._second
    self._steps += 1
    return policy(timestep)


def run_episode(first, second, env, switch_steps, measure_steps):
  """One episode: `first` drives for `switch_steps` steps, then `second`. Returns its record."""
  heading = env.task.heading
  speed = episode.CommandVelocity(direction=(np.cos(heading), np.sin(heading)))
  ending = episode.Ending()
  metrics = episode.run_episode(_Handover(first, second, switch_steps), env, [speed, ending])
  fell, steps = metrics['fell'], metrics['steps']
  whole = not ending.terminated  # It ran to its end unless it fell or diverged.
  return {'fell': fell, 'fell_after_switch': fell and steps > switch_steps,
          'diverged': metrics['diverged'],
          'fall_time': round(steps * env.control_timestep(), 3) if fell else None,
          'speed_last': float(np.mean(speed.speeds[-measure_steps:])) if whole else None}


def run_pair(first, second, env, random, episodes, seed, switch_steps, measure_steps):
  """`episodes` episodes of one pair in `env`, its task's RandomState reseeded with `seed`, so
  that every pair gets the same starts."""
  random.seed(seed)
  records = [run_episode(first, second, env, switch_steps, measure_steps)
             for _ in range(episodes)]
  before = sum(r['fell'] and not r['fell_after_switch'] for r in records)
  after = sum(r['fell_after_switch'] for r in records)
  speeds = [r['speed_last'] for r in records if r['speed_last'] is not None]
  return {'episodes': episodes, 'falls': before + after, 'falls_before_switch': before,
          'falls_after_switch': after, 'fall_rate': (before + after) / episodes,
          'fall_rate_after_switch': after / (episodes - before) if episodes > before else None,
          'diverged': sum(r['diverged'] for r in records),
          'speed_last': float(np.mean(speeds)) if speeds else None,
          'fall_times': [r['fall_time'] for r in records if r['fell']]}


def totals(pairs):
  """Falls and rates over `pairs` (results of `run_pair`), and the mean of their speeds."""
  episodes = sum(p['episodes'] for p in pairs)
  falls = sum(p['falls'] for p in pairs)
  before = sum(p['falls_before_switch'] for p in pairs)
  after = sum(p['falls_after_switch'] for p in pairs)
  speeds = [p['speed_last'] for p in pairs if p['speed_last'] is not None]
  return {'episodes': episodes, 'falls': falls,
          'fall_rate': falls / episodes if episodes else None,
          'falls_before_switch': before, 'falls_after_switch': after,
          'fall_rate_after_switch': after / (episodes - before) if episodes > before else None,
          'mean_speed_last': float(np.mean(speeds)) if speeds else None}


def run(primitive_paths, episodes=10, seed=0, switch_time=3.0, duration=6.0, measure_time=2.0,
        domain='locogen_ant', progress=print):
  """Runs the protocol on `{name: policy file}` of primitives; returns the results (JSON-able).

  Every name must be a fixed-heading walk task (walk_pos_x, ...), whose heading j walks along.
  """
  if not 0 < switch_time < duration or not 0 < measure_time <= duration - switch_time:
    raise ValueError(f'Need 0 < switch_time < duration and 0 < measure_time <= duration - '
                     f'switch_time, got {switch_time}, {duration} and {measure_time}.')
  unknown = [name for name in primitive_paths if name not in locogen_suite.HEADINGS]
  if unknown:
    raise ValueError(f'{unknown} are not walk tasks with a heading: '
                     f'{list(locogen_suite.HEADINGS)}.')
  loaded = {name: policies.load_policy(path) for name, path in primitive_paths.items()}
  envs, randoms = {}, {}
  for name in loaded:
    # One environment per heading; its task's own RandomState, reseeded for each pair.
    randoms[name] = np.random.RandomState(seed)
    envs[name] = locogen_suite.load(domain, 'walk', task_kwargs={
        'heading': locogen_suite.HEADINGS[name], 'time_limit': duration,
        'random': randoms[name]})
  dt = next(iter(envs.values())).control_timestep()
  switch_steps = int(round(switch_time / dt))
  measure_steps = max(1, int(round(measure_time / dt)))
  pairs, started = [], time.time()
  names = list(loaded)
  for index, (first, second) in enumerate(itertools.product(names, names), 1):
    result = run_pair(loaded[first], loaded[second], envs[second], randoms[second], episodes,
                      seed, switch_steps, measure_steps)
    pairs.append(dict({'from': first, 'to': second}, **result))
    if progress:
      progress(f'[{index}/{len(names) ** 2}] {first:>10} -> {second:<10} falls '
               f'{result["falls"]}/{episodes} ({result["falls_before_switch"]} before the '
               f'switch), speed {_fmt(result["speed_last"])} m/s '
               f'({time.time() - started:.0f} s)')
  for env in envs.values():
    env.close()
  return {'protocol': 'switch', 'seed': seed, 'episodes_per_pair': episodes,
          'switch_time': switch_time, 'duration': duration, 'measure_time': measure_time,
          'domain': domain, 'primitives': {name: {'path': path, 'sha256': policies.sha256(path)}
                                           for name, path in primitive_paths.items()},
          'pairs': pairs, 'overall': totals([p for p in pairs if p['from'] != p['to']]),
          'reference': totals([p for p in pairs if p['from'] == p['to']])}


def _fmt(value, spec='.2f'):
  return '-' if value is None else format(value, spec)


def _grid(results, cell):
  """A markdown table, rows the first primitive and columns the second."""
  names = list(results['primitives'])
  by_pair = {(p['from'], p['to']): p for p in results['pairs']}
  lines = ['| from \\ to | ' + ' | '.join(names) + ' |', '|' + '---|' * (len(names) + 1)]
  for first in names:
    lines.append(f'| {first} | ' + ' | '.join(cell(by_pair[first, second])
                                             for second in names) + ' |')
  return lines


def _falls(pair):
  text = f'{pair["falls"]}/{pair["episodes"]}'
  if pair['falls_before_switch']:
    text += f' ({pair["falls_before_switch"]} before)'
  return text + (' (no switch)' if pair['from'] == pair['to'] else '')


def _rate(summary, results):
  return (f'{summary["falls"]}/{summary["episodes"]} episodes fell '
          f'({_fmt(summary["fall_rate"], ".1%")}): {summary["falls_after_switch"]} after '
          f'{results["switch_time"]:g} s ({_fmt(summary["fall_rate_after_switch"], ".1%")} of '
          f'those still up then), {summary["falls_before_switch"]} before; speed in the last '
          f'{results["measure_time"]:g} s, the mean of the pairs\', '
          f'{_fmt(summary["mean_speed_last"])} m/s')


def table(results):
  """The markdown report: falls per pair, speed per pair, and the overall rates."""
  r = results
  lines = [f'Switch protocol: walk with the row\'s primitive for {r["switch_time"]:g} s, then with '
           f'the column\'s until {r["duration"]:g} s; {r["episodes_per_pair"]} episodes per pair '
           f'(seed {r["seed"]}), the same starts for every pair (random initial yaw).', '',
           'Falls anywhere in the episode (falls before the switch, by the row\'s primitive, in '
           'brackets):', '']
  lines += _grid(r, _falls)
  lines += ['', f'Speed along the column\'s heading in the last {r["measure_time"]:g} s (m/s, '
            'over the episodes still up):', '']
  lines += _grid(r, lambda pair: _fmt(pair['speed_last']))
  lines += ['', f'Overall, over the {len(r["pairs"]) - len(r["primitives"])} switching pairs: '
            f'{_rate(r["overall"], r)}.',
            f'Reference without a switch (the diagonal): {_rate(r["reference"], r)}.']
  return '\n'.join(lines)


def plot(results, path):
  """Heatmaps of the fall rate and of the speed after the switch, per pair."""
  plt = plots._pyplot()  # pylint: disable=protected-access
  names = list(results['primitives'])
  by_pair = {(p['from'], p['to']): p for p in results['pairs']}
  rates = np.array([[by_pair[a, b]['fall_rate'] for b in names] for a in names])
  speeds = np.array([[np.nan if by_pair[a, b]['speed_last'] is None else
                      by_pair[a, b]['speed_last'] for b in names] for a in names])
  fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
  panels = ((axes[0], rates, 'Reds', (0, max(0.2, np.nanmax(rates))),
             'fall rate (a fall anywhere in the episode)'),
            (axes[1], speeds, 'viridis', (0, 3), f'speed in the last '
             f'{results["measure_time"]:g} s (m/s)'))
  for ax, values, colours, (low, high), title in panels:
    image = ax.imshow(values, cmap=colours, vmin=low, vmax=high)
    fig.colorbar(image, ax=ax, fraction=0.046)
    for (row, column), value in np.ndenumerate(values):
      pair = by_pair[names[row], names[column]]
      text = _falls(pair).replace(' (no switch)', '') if values is rates else _fmt(value)
      dark = (value >= 0.6 * high) == (values is rates)  # Reds darken, viridis lightens.
      ax.text(column, row, text, ha='center', va='center', fontsize=8, color='w' if dark else 'k')
    for diagonal in range(len(names)):  # The pairs that never switch.
      ax.add_patch(plt.Rectangle((diagonal - 0.5, diagonal - 0.5), 1, 1, fill=False, ls='--',
                                 lw=1, color='grey'))
    ax.set(xticks=range(len(names)), yticks=range(len(names)), xlabel='then (j)',
           ylabel='first (i)', title=title)
    ax.set_xticklabels(names, rotation=20)
    ax.set_yticklabels(names)
  overall = results['overall']
  fig.suptitle(f'Switching primitives after {results["switch_time"]:g} s '
               f'({results["episodes_per_pair"]} episodes per pair; the diagonal never switches); '
               f'overall {overall["falls"]}/{overall["episodes"]} fell', fontsize=10)
  fig.tight_layout()
  plots._save_figure(fig, path)  # pylint: disable=protected-access


def write(results, out):
  """Writes OUT/switch.json, OUT/switch.md and OUT/switch.png; returns the markdown."""
  markdown = table(results)
  files.write_text(os.path.join(out, 'switch.json'), json.dumps(results, indent=2) + '\n')
  files.write_text(os.path.join(out, 'switch.md'), markdown + '\n')
  plot(results, os.path.join(out, 'switch.png'))
  return markdown


def main(argv):
  del argv
  import torch  # pylint: disable=g-import-not-at-top
  torch.set_num_threads(1)  # Small networks: more threads only contend with other jobs.
  try:
    paths = policies.primitive_paths(FLAGS.pretrained, primitives.PRIMITIVE_TASKS)
    results = run(paths, FLAGS.episodes, FLAGS.seed, FLAGS.switch_time, FLAGS.duration,
                  FLAGS.measure_time, FLAGS.domain)
  except ValueError as e:  # A CheckpointError is a ValueError too.
    sys.exit(f'error: {e}')
  print(write(results, FLAGS.out))


if __name__ == '__main__':
  # Defined here, not on import: compare.py imports this module and defines flags of these names.
  flags.DEFINE_string('pretrained', os.path.join(
      os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'pretrained'),
                      'Folder of the primitives (walk_pos_x.pt, ...).')
  flags.DEFINE_integer('episodes', 10, 'Episodes per ordered pair.', lower_bound=1)
  flags.DEFINE_integer('seed', 0, 'Seed of the episodes.')
  flags.DEFINE_string('out', 'results', 'Folder for switch.json, switch.md and switch.png.')
  flags.DEFINE_string('domain', 'locogen_ant', 'Domain of the walk task.')
  flags.DEFINE_float('switch_time', 3.0, 'Seconds before the switch.')
  flags.DEFINE_float('duration', 6.0, 'Seconds of each episode.')
  flags.DEFINE_float('measure_time', 2.0, 'Seconds at the end over which the speed is measured.')
  app.run(main)
