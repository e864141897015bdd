r"""The curve of a distill_seeded run: what the network alone does, against labels and planner time.

  python benchmarks/distill_curve.py --log=runs/goto_distilled_s0/distill_seeded.csv \
      --out=results/distilled/curve.png

Left: the network's success and falls on compare's moving-goal protocol after each round
(round 0: the network it started from). Right: the share of each round's label variance that
the network's own actions explained before the round's fit (how much the planner still
changed), and after it. The top axis is the planner's time so far, in minutes.
"""

import csv
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np

from agents.utils import files

flags.DEFINE_string('log', None, "A distill_seeded run's distill_seeded.csv.", required=True)
flags.DEFINE_string('out', 'curve.png', 'The PNG to write.')
FLAGS = flags.FLAGS


def column(rows, name):
  return np.array([float(row[name]) if row.get(name) not in (None, '') else np.nan
                   for row in rows])


def main(argv):
  del argv
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use('Agg')
  from matplotlib import pyplot as plt  # pylint: disable=g-import-not-at-top
  with open(FLAGS.log) as f:
    rows = list(csv.DictReader(f))
  labels, minutes = column(rows, 'labels') / 1000, column(rows, 'planner_seconds') / 60
  fig, axes = plt.subplots(1, 2, figsize=(11, 4))
  axes[0].plot(labels, 100 * column(rows, 'moving_success'), 'o-', label='moving goal: success')
  axes[0].plot(labels, 100 * column(rows, 'moving_falls'), 's--', label='moving goal: falls')
  axes[0].set(xlabel='labels (thousands)', ylabel='% of episodes', ylim=(-3, 103),
              title='The network alone, after each round')
  axes[1].plot(labels, column(rows, 'r2_before'), 'o-',
               label="R^2 of the network's own actions (before the fit)")
  axes[1].plot(labels, column(rows, 'r2_fit'), 's--', label='R^2 after the fit (training set)')
  axes[1].set(xlabel='labels (thousands)', ylim=(0, 1), title='How much the planner changes')
  for ax in axes:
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
