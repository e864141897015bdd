r"""The curve of a distill_seeded run: what the network alone does, against labels and planner time.

  python benchmarks/distill_curve.py --log=runs/goto_distilled_s0/distill_seeded.csv \
      --out=results/distilled/curve.png [--rows=rounds_seed1.json]

Left: the network's success and falls on compare's moving-goal protocol after each round
(round 0: the network it started from). Right: the share of each round's label variance that
the network's own actions explained before the round's fit (how much the planner still
changed), and after it. The top axis is the planner's time so far, in minutes. With --rows (the
JSON of `benchmarks/goto_rows.py` over the run's policy_roundK.pt files), a third panel: compare's
goto rows for each round's network, 100 episodes a row.
"""

import csv
import json
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np

from agents.utils import files

flags.DEFINE_string('log', None, "A distill_seeded run's distill_seeded.csv.", required=True)
flags.DEFINE_string('out', 'curve.png', 'The PNG to write.')
flags.DEFINE_string('rows', '', 'Optional: goto_rows.py JSON over the rounds (files named '
                    '..._roundK.pt or round_K.pt).')
FLAGS = flags.FLAGS


def column(rows, name):
  return np.array([float(row[name]) if row.get(name) not in (None, '') else np.nan
                   for row in rows])


def _plot_rows(ax, path, labels_by_round):
  """compare's goto rows per round: success per row and the falls over all of them."""
  with open(path) as f:
    measured = json.load(f)
  points = []
  for name, figures in measured['policies'].items():
    number = int(re.search(r'round_?(\d+)\.pt$', name).group(1))
    points.append((labels_by_round.get(number, np.nan), figures))
  points.sort(key=lambda point: point[0])
  x = [point[0] for point in points]
  for row in points[0][1]['success']:
    ax.plot(x, [100 * p[1]['success'][row] for p in points], 'o-', label=f'{row}: success')
  ax.plot(x, [100 * p[1]['fall_rate'] for p in points], 'ks--', label='falls (all goto rows)')
  ax.set(xlabel='labels (thousands)', ylabel='% of episodes', ylim=(-3, 103),
         title=f"compare's goto rows (seed {measured['seed']}, {measured['episodes']} a row)")
  ax.legend(loc='center right', fontsize=8)


def main(argv):
  del argv
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use('Agg')
  from matplotlib import pyplot as plt  # pylint: disable=g-import-not-at-top
  with open(FLAGS.log) as f:
    rows = list(csv.DictReader(f))
  labels, minutes = column(rows, 'labels') / 1000, column(rows, 'planner_seconds') / 60
  fig, axes = plt.subplots(1, 3 if FLAGS.rows else 2, figsize=(16 if FLAGS.rows else 11, 4))
  axes[0].plot(labels, 100 * column(rows, 'moving_success'), 'o-', label='moving goal: success')
  axes[0].plot(labels, 100 * column(rows, 'moving_falls'), 's--', label='moving goal: falls')
  axes[0].set(xlabel='labels (thousands)', ylabel='% of episodes', ylim=(-3, 103),
              title='The network alone, after each round')
  axes[1].plot(labels, column(rows, 'r2_before'), 'o-',
               label="R^2 of the network's own actions (before the fit)")
  axes[1].plot(labels, column(rows, 'r2_fit'), 's--', label='R^2 after the fit (training set)')
  axes[1].set(xlabel='labels (thousands)', ylim=(0, 1), title='How much the planner changes')
  if FLAGS.rows:
    _plot_rows(axes[2], FLAGS.rows, dict(zip(column(rows, 'round'), labels)))
  for ax in axes[:2]:
    ax.legend(loc='lower right')
    top = ax.secondary_xaxis('top', functions=(
        lambda x: np.interp(x, labels, minutes), lambda m: np.interp(m, minutes, labels)))
    top.set_xlabel('planner minutes (2 cores)')
  fig.tight_layout()
  with files.atomic_path(FLAGS.out) as temporary:
    fig.savefig(temporary, dpi=110, format='png')
  print(f'wrote {FLAGS.out}')


if __name__ == '__main__':
  app.run(main)
