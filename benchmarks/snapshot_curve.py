r"""The learning curve of a joystick run on goto: success, speed and falls against steps and time.

  python benchmarks/snapshot_curve.py --snapshots=runs/joystick_snapshots \
      [--episodes=20] [--out=results/joystick/curve] [--learner_log=RUN/learner.csv]

--snapshots holds copies of a run's policy.pt taken while it trained, each named
policy_uUPDATES_WALLs.pt (benchmarks/snapshot.sh names them so). Each is driven on goto through
`policies.GoalVelocity` (`policies.save_goal_velocity`) and run on compare's rows `train` (--episodes
goals), `headings` and `stand` (one episode per heading), the same seeded episodes for every
snapshot. It writes OUT.json and OUT.png: goto success, mean heading speed, the stand rate and
the fall rate over the three rows, against environment steps and against wall time; with
--learner_log, the curriculum's stage starts (its `stage` column) are drawn as dashed lines. Snapshots already in
OUT.json with the same --episodes are not run again, so it can follow a run that is still going.
"""

import csv
import json
import multiprocessing as mp
import os
import re
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags

from agents import policies
from agents.comparison import measure
from agents.utils import files

flags.DEFINE_string('snapshots', None, 'Folder of policy_uUPDATES_WALLs.pt files.', required=True)
flags.DEFINE_integer('episodes', 20, 'Goals of the train row per snapshot.', lower_bound=1)
flags.DEFINE_integer('steps_per_update', 64 * 64, 'Environment steps per learner update (PPO: '
                     'rollout_length x num_envs).', lower_bound=1)
flags.DEFINE_string('out', 'results/joystick/curve', 'Path of OUT.json and OUT.png, no suffix.')
flags.DEFINE_integer('workers', 2, 'Processes.', lower_bound=1)
flags.DEFINE_string('learner_log', None, 'Optional: the run\'s learner.csv, whose stage column '
                    'marks where each curriculum stage began.')
FLAGS = flags.FLAGS

_NAME = re.compile(r'policy_u(\d+)_(\d+)s\.pt$')


def _point(args):
  path, episodes = args
  with tempfile.TemporaryDirectory() as folder:
    goto = os.path.join(folder, 'goto.pt')
    policies.save_goal_velocity(path, goto)
    train, _ = measure.run_row(goto, 'train', episodes, seed=0)
    headings, _ = measure.run_row(goto, 'headings', 24, seed=0)
    stand, _ = measure.run_row(goto, 'stand', 24, seed=0)
  rows = (train, headings, stand)
  falls = sum(r['fall_rate'] * r['episodes'] for r in rows) / sum(r['episodes'] for r in rows)
  return {'success': train['success_rate'], 'heading_speed': headings['mean_speed'],
          'stand_rate': stand['stand_rate'], 'fall_rate': falls}


def _stage_starts(path):
  """[(steps, wall seconds, stage)] where the log's stage column changes."""
  with open(path) as f:
    rows = list(csv.DictReader(f))
  starts, stage = [], None
  for row in rows:
    if row.get('stage') not in (None, '') and int(float(row['stage'])) != stage:
      stage = int(float(row['stage']))
      starts.append((int(float(row['steps'])), float(row['wall_seconds']), stage))
  return starts[1:]


def _plot(points, path, stage_starts=()):
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use('Agg')
  import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
  fig, axes = plt.subplots(2, 4, figsize=(15, 6), sharey='col')
  for row, (x_key, x_label, scale) in enumerate((('steps', 'environment steps (M)', 1e-6),
                                                 ('wall_seconds', 'wall time (min)', 1 / 60))):
    x = [p[x_key] * scale for p in points]
    for ax, key, label in zip(axes[row], ('success', 'heading_speed', 'stand_rate', 'fall_rate'),
                              ('goto success (train row)', 'heading speed (m/s)',
                               'still within 2 s (stand row)', 'falls (train, headings, stand)')):
      ax.plot(x, [p.get(key, float('nan')) for p in points], 'o-')
      for start in stage_starts:
        ax.axvline(start[row] * scale, color='grey', ls='--', lw=0.8)
      ax.set(xlabel=x_label, title=label if row == 0 else None)
      ax.grid(alpha=0.3)
  fig.suptitle('joystick PPO run, snapshots driven on goto by velocity' +
               (' (dashed: curriculum stages)' if stage_starts else ''))
  fig.tight_layout()
  with tempfile.NamedTemporaryFile(suffix='.png', dir=os.path.dirname(path) or '.',
                                   delete=False) as f:
    fig.savefig(f.name, dpi=100)
  os.replace(f.name, path)
  plt.close(fig)


def main(argv):
  del argv
  snapshots = sorted((int(m.group(1)), int(m.group(2)), os.path.join(FLAGS.snapshots, name))
                     for name in os.listdir(FLAGS.snapshots)
                     for m in [_NAME.match(name)] if m)
  if not snapshots:
    sys.exit(f'error: no policy_uUPDATES_WALLs.pt files in {FLAGS.snapshots}.')
  try:
    with open(FLAGS.out + '.json') as f:
      done = {p['snapshot']: p for p in json.load(f)
              if p.get('episodes') == FLAGS.episodes and 'stand_rate' in p}
  except (OSError, ValueError):
    done = {}
  todo = [(path, FLAGS.episodes) for _, _, path in snapshots
          if os.path.basename(path) not in done]
  points = []
  with mp.get_context('spawn').Pool(FLAGS.workers) as pool:
    results = iter(pool.imap(_point, todo))
    for updates, wall, path in snapshots:
      name = os.path.basename(path)
      point = done.get(name) or dict(next(results), steps=updates * FLAGS.steps_per_update,
                                     wall_seconds=wall, snapshot=name, episodes=FLAGS.episodes)
      points.append(point)
      print(f'{point["steps"] / 1e6:5.1f}M steps {wall / 60:5.1f} min: success '
            f'{point["success"]:.0%}  speed {point["heading_speed"]:.2f} m/s  stand '
            f'{point["stand_rate"]:.0%}  falls {point["fall_rate"]:.1%}', flush=True)
  os.makedirs(os.path.dirname(FLAGS.out) or '.', exist_ok=True)
  files.write_text(FLAGS.out + '.json', json.dumps(points, indent=2) + '\n')
  _plot(points, FLAGS.out + '.png',
        _stage_starts(FLAGS.learner_log) if FLAGS.learner_log else ())
  print(f'wrote {FLAGS.out}.json and {FLAGS.out}.png')


if __name__ == '__main__':
  app.run(main)
