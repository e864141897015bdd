"""compare.py's plots: paths, success against distance, speed per heading, learning curves.

They need matplotlib (the 'plots' extra) and draw on its file-only Agg back end.
"""

import csv
import math
import os

import numpy as np

from agents.comparison import protocols
from agents.utils import files


def plot_trajectories(records, out, goal_radius, distance=protocols.get('compass').goal_distance):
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
      goal = distance * np.array([math.cos(record['label']), math.sin(record['label'])])
      ax.add_patch(plt.Circle(goal, goal_radius, fill=False, color='k', lw=0.8))
    ax.plot(0, 0, 'k+')
    ax.set(title=method, xlim=(-7, 7), ylim=(-7, 7), aspect='equal', xlabel='x (m)')
  axes[0][0].set_ylabel('y (m)')
  # Wrapped onto two lines where one panel is too narrow for the whole title.
  fig.suptitle('Paths to goals 5 m away' + ('\n' if len(methods) < 2 else ' ') +
               '(green: success, orange: missed, red: fell)')
  fig.tight_layout()
  _save_figure(fig, os.path.join(out, 'trajectories.png'))


def plot_success_by_distance(records, out, held_out_from):
  """Success rate against the initial goal distance; goals beyond `held_out_from` are held out."""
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
  ax.axvline(held_out_from, color='grey', ls=':', lw=1)
  ax.text(held_out_from + 0.1, 0.05, 'held out ->', color='grey')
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


def plot_learning_curves(logs, out):
  """Episode return (per control step) against control steps, from the runs' CSV logs.

  `logs` is {method: the training log its policy file names}; a block-alternate log
  (block_alternate.csv) gets its own panel. Nothing is drawn when no method has a log (the
  planner alone, say).
  """
  if not any(log and os.path.exists(log) for log in logs.values()):
    return
  plt = _pyplot()
  fig, axes = plt.subplots(1, 2, figsize=(11, 4))
  ax = axes[0]
  plotted = []
  for method, log in logs.items():
    if not log or not os.path.exists(log) or not log.endswith('episodes.csv'):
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
  alternating = [log for log in logs.values() if log and log.endswith('block_alternate.csv')]
  if alternating and os.path.exists(alternating[0]):
    # Block-alternate: the primitives' speed per cycle, and pi's fit.
    log = alternating[0]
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
