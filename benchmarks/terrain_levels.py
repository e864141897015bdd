r"""Names the rough ground's two levels by their rule: walk_takeover on goto_rough, zero-shot.

  python benchmarks/terrain_levels.py [--roughness=0,0.05,0.1,0.15,0.2,0.3,0.4] \
      [--episodes=50] [--seed=0] [--out=results/terrain/levels.json] [--workers=2]

The controller is `walk_takeover` through `GoalVelocity` (distill_seeded's start), on goto's
episodes (goals 1-8 m away, 15 s) on rough ground of each --roughness (m, lowest to highest
point). The rule (issue 34): *gentle* is the largest roughness at which it still reaches 90 %
of the goals, *hard* the smallest at which it reaches fewer than 50 %. Prints success and falls
per level and the two levels; writes them to --out (JSON) and a plot beside it (PNG).
"""

import json
import multiprocessing
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags

from agents import policies
from agents.comparison import controllers
from agents.comparison import measure
from agents.comparison import protocols
from agents.utils import files
from agents.utils import repository

flags.DEFINE_list('roughness', ['0', '0.05', '0.1', '0.15', '0.2', '0.3', '0.4'],
                  'Roughness levels to measure (m).')
flags.DEFINE_string('policy', 'walk_takeover', 'The walker (a file or a pretrained name).')
flags.DEFINE_integer('episodes', 50, 'Episodes per level.', lower_bound=1)
flags.DEFINE_integer('seed', 0, 'Seed of the episodes.')
flags.DEFINE_integer('workers', 2, 'Processes.', lower_bound=1)
flags.DEFINE_string('out', 'results/terrain/levels.json', 'JSON file for the figures.')
FLAGS = flags.FLAGS

GENTLE_SUCCESS = 0.9  # The rule's two bars.
HARD_SUCCESS = 0.5


def levels(success):
  """(gentle, hard) from {roughness: success rate}: the largest roughness with at least
  GENTLE_SUCCESS, and the smallest with less than HARD_SUCCESS (None where none is)."""
  gentle = [r for r, s in success.items() if s >= GENTLE_SUCCESS]
  hard = [r for r, s in success.items() if s < HARD_SUCCESS]
  return (max(gentle) if gentle else None), (min(hard) if hard else None)


def _level(args):
  controller, roughness, episodes, seed = args
  protocol = protocols.Protocol(f'rough_{roughness:g}', 'goto on rough ground',
                                task='goto_rough', task_kwargs=(('roughness', roughness),))
  metrics, _ = measure.run_row(controller, protocol, episodes, seed)
  return roughness, metrics


def main(argv):
  del argv
  try:
    roughness = sorted(float(r) for r in FLAGS.roughness)
  except ValueError:
    sys.exit(f'error: --roughness must be numbers of metres, got {FLAGS.roughness}.')
  controller = controllers.GoalVelocityController(policies.pretrained.resolve(FLAGS.policy))
  jobs = [(controller, r, FLAGS.episodes, FLAGS.seed) for r in roughness]
  rows = {}
  with multiprocessing.get_context('spawn').Pool(FLAGS.workers) as pool:
    for r, metrics in pool.imap_unordered(_level, jobs):
      rows[r] = metrics
      print(f'roughness {r:g} m: success {metrics["success_rate"]:.0%}, falls '
            f'{metrics["fall_rate"]:.0%}', flush=True)
  success = {r: rows[r]['success_rate'] for r in roughness}
  gentle, hard = levels(success)
  policy = repository.recorded_path(controller.path)
  wrapper = (f'GoalVelocity (slow within {controller.slow_distance:g} m, stop within '
             f'{controller.stop_radius:g} m)')
  print(f'gentle: {gentle} m, hard: {hard} m ({policy} through {wrapper}, {FLAGS.episodes} '
        f'episodes a level, seed {FLAGS.seed})')
  files.write_text(FLAGS.out, json.dumps(
      {'policy': policy, 'wrapper': wrapper, 'episodes': FLAGS.episodes, 'seed': FLAGS.seed,
       'gentle': gentle, 'hard': hard,
       'levels': {f'{r:g}': {'success_rate': rows[r]['success_rate'],
                             'fall_rate': rows[r]['fall_rate'],
                             'mean_final_distance': rows[r]['mean_final_distance']}
                  for r in roughness}}, indent=1) + '\n')
  _plot(roughness, rows, gentle, hard, os.path.splitext(FLAGS.out)[0] + '.png')


def _plot(roughness, rows, gentle, hard, path):
  try:
    import matplotlib  # pylint: disable=g-import-not-at-top
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt  # pylint: disable=g-import-not-at-top
  except ImportError:
    print('matplotlib is not installed: no plot (pip install -e .[plots]).')
    return
  figure, axis = plt.subplots(figsize=(5, 3.2))
  axis.plot(roughness, [rows[r]['success_rate'] for r in roughness], 'o-', label='success')
  axis.plot(roughness, [rows[r]['fall_rate'] for r in roughness], 's--', label='falls')
  for value, name in ((gentle, 'gentle'), (hard, 'hard')):
    if value is not None:
      axis.axvline(value, color='grey', lw=0.8)
      axis.text(value, 1.02, name, ha='center', fontsize=8)
  axis.axhline(GENTLE_SUCCESS, color='green', lw=0.5, ls=':')
  axis.axhline(HARD_SUCCESS, color='red', lw=0.5, ls=':')
  axis.set_xlabel('roughness (m, lowest to highest point)')
  axis.set_ylabel('share of episodes')
  axis.set_ylim(0, 1.08)
  axis.legend(fontsize=8)
  axis.set_title('walk_takeover through GoalVelocity on goto_rough', fontsize=9)
  figure.tight_layout()
  with files.atomic_path(path) as temporary:
    figure.savefig(temporary, format='png', dpi=110)
  plt.close(figure)
  print(f'wrote {path}')


if __name__ == '__main__':
  app.run(main)
