r"""Compares training runs at equal environment steps, from their episodes.csv files.

  python benchmarks/compare_runs.py --runs=runs/walk_pos_x_ppo_s0,runs/walk_pos_x_reinforce_s0 \
      [--labels=PPO,REINFORCE] [--at=500000,1000000,2000000] [--plot=benchmarks/results/ppo_vs_reinforce.png]

For each run and each step count it prints the mean speed along the command (m/s), return and
episode length of the episodes that ended in the 5% of steps before that count, and the wall
time the run had taken to get there (from learner.csv). The plot shows the speed curves against
steps and against wall time.
"""

import csv
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np

from agents.utils import files

flags.DEFINE_list('runs', None, 'Run folders (each with episodes.csv).', required=True)
flags.DEFINE_list('labels', None, 'A label per run; default: the folder names.')
flags.DEFINE_list('at', ['500000', '1000000', '2000000', '4000000', '7000000'],
                  'Step counts at which to compare.')
flags.DEFINE_string('plot', None, 'Write the speed curves to this PNG.')
FLAGS = flags.FLAGS


def _read(path):
  with open(path) as f:
    return list(csv.DictReader(f))


def _window(rows, steps, width):
  return [r for r in rows if steps - width < float(r['steps']) <= steps]


def main(argv):
  del argv
  labels = FLAGS.labels or [os.path.basename(os.path.normpath(r)) for r in FLAGS.runs]
  if len(labels) != len(FLAGS.runs):
    sys.exit('error: give one label per run.')
  at = [int(a) for a in FLAGS.at]
  curves, walls = {}, {}
  print(f'{"run":<22} {"steps":>10} {"speed m/s":>10} {"return":>8} {"length":>7} {"wall min":>9}')
  for label, run in zip(labels, FLAGS.runs):
    episodes = _read(os.path.join(run, 'episodes.csv'))
    learner = _read(os.path.join(run, 'learner.csv'))
    curves[label] = np.array([(float(r['steps']), float(r['speed'])) for r in episodes])
    # Each episode's wall time, read off the learner's (steps, wall_seconds) log.
    logged = np.array([(float(r['steps']), float(r['wall_seconds'])) for r in learner])
    walls[label] = np.interp(curves[label][:, 0], logged[:, 0], logged[:, 1]) / 60
    for steps in at:
      window = _window(episodes, steps, 0.05 * steps)
      if not window or float(episodes[-1]['steps']) < steps:
        continue
      wall = next((float(r['wall_seconds']) for r in learner if float(r['steps']) >= steps),
                  float('nan'))
      mean = lambda key: np.mean([float(r[key]) for r in window])
      print(f'{label:<22} {steps:>10,} {mean("speed"):>10.2f} {mean("episode_return"):>8.1f} '
            f'{mean("episode_length"):>7.0f} {wall / 60:>9.1f}')
  if FLAGS.plot:
    import matplotlib  # pylint: disable=g-import-not-at-top
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    figure, (by_steps, by_time) = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for label, curve in curves.items():
      window = max(1, len(curve) // 100)
      smooth = np.convolve(curve[:, 1], np.ones(window) / window, mode='valid')
      by_steps.plot(curve[window - 1:, 0], smooth, label=label)
      by_time.plot(walls[label][window - 1:], smooth, label=label)
    by_steps.set_xlabel('environment steps')
    by_time.set_xlabel('wall time (min)')
    by_steps.set_ylabel('episode mean speed along the command (m/s)')
    for axis in (by_steps, by_time):
      axis.grid(alpha=0.3)
    by_steps.legend()
    figure.tight_layout()
    with files.atomic_path(FLAGS.plot) as temporary:
      figure.savefig(temporary, dpi=120)


if __name__ == '__main__':
  app.run(main)
