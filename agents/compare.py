r"""Compares the generalising controllers on goto, held-out goals, a moving goal and 24 headings.

  python agents/compare.py [--methods=steer,selector,...] [--pretrained=agents/pretrained]
      [--episodes=100] [--seed=0] [--out=results] [--workers=2] [--video=true] [--reuse]

The controllers are those the registered methods declare (`agents/registry.py`) whose files are
in --pretrained. Every one runs the same seeded episodes, at least --episodes per row; the rows
are the protocols in agents/comparison/protocols.py (train, far, compass, moving, headings).
It writes OUT/compare.json, OUT/compare.md (the table it prints) and PNG plots: trajectories to a
fan of goals, success against goal distance and, from the training logs the policy files name,
learning curves. With --video it renders the best controller walking to a sequence of goals
(OUT/goto_best.mp4). A controller run through a wrapper (such as StopAtGoal) is named with it.
"""

import json
import multiprocessing as mp
import os
import sys
import time

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault('MUJOCO_GL', 'egl')

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags

import locogen_suite
from agents import evaluate
from agents import files
from agents import policies
from agents import primitives
from agents import registry
from agents import video
from agents.comparison import plots
from agents.comparison import protocols
from agents.comparison import runner

PRETRAINED = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'pretrained')

FLAGS = flags.FLAGS


def record_video(policy_path, path, seed=0, domain='locogen_ant'):
  """The controller walking to three goals in turn (the moving-goal row's first episode)."""
  policy = runner.load(policy_path)
  env = locogen_suite.load(domain, 'goto', task_kwargs={'random': seed})
  [(kwargs, jump, _)] = protocols.episodes_of('moving', 1, seed, env.control_timestep())
  env.close()
  env = locogen_suite.load(domain, 'goto', task_kwargs=dict(kwargs, random=seed))
  # 10 frames/s (every other control step) is plenty and halves the file.
  with video.Recorder(path, fps=10, camera='top', height=240, width=240, every=2) as recorder:
    evaluate.run_episode(policy, env, recorder=recorder, before_step=jump)
  env.close()


def _display_name(method, policy):
  """`method`, with the wrappers its policy file records (e.g. 'stop at goal (0.5 m)')."""
  return ' + '.join([method] + policies.wrappers(policy))


def main(argv):
  del argv
  controllers = registry.controllers()
  methods = FLAGS.methods or [m for m, name in controllers.items()
                              if os.path.isfile(os.path.join(FLAGS.pretrained, name))]
  unknown = [m for m in methods if m not in controllers]
  if unknown:
    sys.exit(f'error: unknown methods {unknown}; valid methods: {list(controllers)}.')
  paths = {m: os.path.join(FLAGS.pretrained, controllers[m]) for m in methods}
  missing = [p for p in paths.values() if not os.path.isfile(p)]
  if missing or not methods:
    sys.exit(f'error: missing policy files {missing or list(controllers.values())} in '
             f'{FLAGS.pretrained}; train them with agents/run.py --task=goto --agent=METHOD '
             '(README, "Generalising") or choose --methods.')
  loaded = {m: runner.load(paths[m]) for m in methods}
  names = {m: _display_name(m, loaded[m]) for m in methods}
  logs = {m: loaded[m].metadata.get('training_log') for m in methods}
  store = runner.ResultStore(FLAGS.out, FLAGS.seed, FLAGS.episodes)
  results = {m: {} for m in methods}
  records = {m: {} for m in methods}
  digests = {m: policies.sha256(paths[m]) for m in methods}
  if FLAGS.reuse:
    for method in methods:
      saved = store.saved(method, digests[method])
      if saved is not None:
        results[method], records[method] = saved['rows'], saved['plot_records']
        print(f'{method}: reusing {store.path(method)}')
  jobs = [(m, paths[m], row, FLAGS.episodes, FLAGS.seed, FLAGS.domain) for m in methods
          for row in protocols.ROWS if row not in results[m]]
  started = time.time()
  with mp.get_context('spawn').Pool(FLAGS.workers) as pool:
    for done, (method, row, metrics, recs) in enumerate(pool.imap_unordered(runner.job, jobs), 1):
      results[method][row] = metrics
      records[method][row] = recs
      print(f'[{done}/{len(jobs)}] {method:>16} {row:<9} success '
            f'{runner.fmt(metrics.get("success_rate"), ".0%")}  '
            f'falls {metrics["fall_rate"]:.0%}  ({time.time() - started:.0f} s)', flush=True)
      if len(results[method]) == len(protocols.ROWS):  # Saved at once: a killed run keeps it.
        store.save(method, paths[method], digests[method], results[method], records[method])
  costs = {m: runner.runtime_cost(paths[m], domain=FLAGS.domain) for m in methods}
  extra = {}
  try:
    primitive_paths = policies.primitive_paths(FLAGS.pretrained, primitives.PRIMITIVE_TASKS)
  except ValueError:
    primitive_paths = None
  if primitive_paths:
    reference = next(iter(primitive_paths.values()))
    extra['1 primitive, torch (load_policy)'] = runner.runtime_cost(reference, domain=FLAGS.domain)
    extra.update(runner.stacking_costs(primitive_paths, domain=FLAGS.domain))
  markdown = runner.table(results, costs, names)
  if extra:
    markdown += '\n\nRuntime cost per control step for reference: ' + '; '.join(
        f'{label} {cost:.0f} us' for label, cost in extra.items()) + '.'
  costs.update(extra)
  print(markdown)
  os.makedirs(FLAGS.out, exist_ok=True)
  files.write_text(os.path.join(FLAGS.out, 'compare.md'), markdown + '\n')
  files.write_text(os.path.join(FLAGS.out, 'compare.json'), json.dumps(
      {'seed': FLAGS.seed, 'episodes_per_row': FLAGS.episodes, 'results': results,
       'cost_us_per_step': costs, 'policies': paths, 'names': names}, indent=2) + '\n')
  for method in methods:
    store.save(method, paths[method], digests[method], results[method], records[method],
               costs[method])
  goal_radius = locogen_suite.GOAL_RADIUS
  plots.plot_trajectories(records, FLAGS.out, goal_radius)
  far = dict(protocols.get('far').task_kwargs)['goal_distance']
  plots.plot_success_by_distance(records, FLAGS.out, held_out_from=far[0])
  plots.plot_headings(results, FLAGS.out)
  plots.plot_learning_curves(logs, FLAGS.out)
  if FLAGS.video:
    best = max(methods, key=lambda m: (results[m]['train'].get('success_rate', 0),
                                       -results[m]['train']['fall_rate']))
    record_video(paths[best], os.path.join(FLAGS.out, 'goto_best.mp4'), FLAGS.seed, FLAGS.domain)
    print(f'video of {best}: {os.path.join(FLAGS.out, "goto_best.mp4")}')


if __name__ == '__main__':
  flags.DEFINE_list('methods', None, 'Controllers to compare (default: every registered one whose '
                    'file is in --pretrained).')
  flags.DEFINE_string('pretrained', PRETRAINED, 'Folder of the policy files.')
  flags.DEFINE_string('domain', 'locogen_ant', 'Domain whose goto task the rows run.')
  flags.DEFINE_integer('episodes', 100, 'Episodes per row (at least).', lower_bound=1)
  flags.DEFINE_integer('seed', 0, 'Seed of the episodes.')
  flags.DEFINE_string('out', 'results', 'Folder for the table, JSON and plots.')
  flags.DEFINE_integer('workers', min(2, os.cpu_count() or 1), 'Processes.', lower_bound=1)
  flags.DEFINE_bool('video', True, 'Render the best controller to OUT/goto_best.mp4.')
  flags.DEFINE_bool('reuse', False, 'Reuse OUT/methods/METHOD.json where it was made with the '
                    'same policy file (by SHA-256), seed and episode count.')
  app.run(main)
