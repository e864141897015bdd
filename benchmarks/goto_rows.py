r"""compare.py's goto rows for several policy files, such as the rounds of one run.

  python benchmarks/goto_rows.py --policies=runs/goto_distilled_s0/policy_round*.pt \
      [--rows=train,far,compass,moving] [--episodes=100] [--seed=1] [--out=rows.json]

The same seeded episodes as compare.py (`comparison.measure.run_row`) for every file, on
--workers processes. Choosing among a run's rounds on --seed=1 leaves compare.py's seed-0
episodes as a test they were not chosen on. Prints success per row and the fall rate over all
the rows' episodes, and writes them to --out (JSON) if given.
"""

import glob
import json
import multiprocessing
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags

from agents.comparison import measure
from agents.utils import files
from agents.utils import repository

flags.DEFINE_list('policies', None, 'Policy files (globs allowed).', required=True)
flags.DEFINE_list('rows', ['train', 'far', 'compass', 'moving'], "compare.py's goto rows.")
flags.DEFINE_integer('episodes', 100, 'Episodes per row (at least).', lower_bound=1)
flags.DEFINE_integer('seed', 1, 'Seed of the episodes (compare.py reports seed 0).')
flags.DEFINE_integer('workers', 2, 'Processes.', lower_bound=1)
flags.DEFINE_string('out', '', 'A JSON file for the figures.')
FLAGS = flags.FLAGS


def _row(args):
  path, row, episodes, seed = args
  metrics, _ = measure.run_row(path, row, episodes, seed)
  return path, row, metrics


def main(argv):
  del argv
  paths = [p for pattern in FLAGS.policies for p in sorted(glob.glob(pattern)) or [pattern]]
  missing = [p for p in paths if not os.path.isfile(p)]
  if missing:
    sys.exit(f'error: no policy file at {missing}')
  jobs = [(p, row, FLAGS.episodes, FLAGS.seed) for p in paths for row in FLAGS.rows]
  results = {p: {} for p in paths}
  with multiprocessing.get_context('spawn').Pool(FLAGS.workers) as pool:
    for path, row, metrics in pool.imap_unordered(_row, jobs):
      results[path][row] = metrics
      print(f'{path} {row}: {metrics["success_rate"]:.0%}, falls {metrics["fall_rate"]:.1%}',
            file=sys.stderr, flush=True)
  print(f'{"policy":48s} ' + ' '.join(f'{row:>8s}' for row in FLAGS.rows) + '    falls')
  summary = {}
  for path in paths:
    rows = results[path]
    falls = (sum(m['fall_rate'] * m['episodes'] for m in rows.values()) /
             sum(m['episodes'] for m in rows.values()))
    summary[repository.recorded_path(path)] = {
        'success': {row: rows[row]['success_rate'] for row in FLAGS.rows}, 'fall_rate': falls,
        'rows': rows}
    print(f'{path:48s} ' + ' '.join(f'{rows[row]["success_rate"]:8.0%}' for row in FLAGS.rows)
          + f' {falls:8.1%}')
  if FLAGS.out:
    files.write_text(FLAGS.out, json.dumps({'seed': FLAGS.seed, 'episodes': FLAGS.episodes,
                                            'policies': summary}, indent=1) + '\n')


if __name__ == '__main__':
  app.run(main)
