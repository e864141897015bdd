r"""Compares the generalising controllers on goto, held-out goals, a moving goal and 24 headings.

  python agents/compare.py [--methods=steer,selector,...] [--pretrained=agents/pretrained]
      [--episodes=100] [--planner_episodes=30] [--mpc=OPTIONS] [--seed=0] [--out=results]
      [--workers=2] [--video=true] [--reuse] [--rows=train,push]

The controllers are those the registered methods declare (`agents/registry.py`) whose
files are in --pretrained, and `mpc`, the sampling planner (agents/planning/planner.py, with the
--mpc options), which needs no file. It plans at about 2x real time, so its rows run
--planner_episodes each, and the table says so. Every controller runs the same seeded episodes,
at least --episodes per row; the rows
are the protocols in agents/comparison/protocols.py (train, far, compass, moving, headings, turn,
stand, push), or those --rows names: `--rows=terrain` runs goto on ground no controller was
trained on (rough_gentle, rough_hard, obstacles; locogen_suite/terrain.py), `--rows=all` all.
It writes OUT/compare.json, OUT/compare.md (the table it prints) and PNG plots: trajectories to a
fan of goals, success against goal distance and, from the training logs the policy files name,
learning curves. With --video it renders the best controller walking to a sequence of goals
(OUT/goto_best.mp4). With --switch_episodes (default 10) it also runs the switch protocol on the
four primitives in --pretrained (agents/comparison/switch.py: walk 3 s with one, then 3 s with
another) and writes OUT/switch.json, .md and .png. A controller run through a wrapper (such as StopAtGoal) is named with it.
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

from agents import episode
from agents import policies
from agents import registry
from agents.comparison import controllers as comparison_controllers
from agents.comparison import plots
from agents.comparison import protocols
from agents.comparison import measure
from agents.comparison import switch
from agents.policies import primitives
from agents.utils import files
from agents.utils import repository
from agents.utils import video
import locogen_suite

PLANNER = 'mpc'  # The sampling planner: a controller with no file.
PRETRAINED = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'pretrained')

FLAGS = flags.FLAGS


def record_video(controller, path, seed=0, domain='locogen_ant'):
  """The controller walking to three goals in turn (the moving-goal row's first episode)."""
  env = locogen_suite.load(domain, 'goto', task_kwargs={'random': seed})
  [(kwargs, jump, _)] = protocols.episodes_of('moving', 1, seed, env.control_timestep())
  env.close()
  env = locogen_suite.load(domain, 'goto', task_kwargs=dict(kwargs, random=seed))
  policy = controller.policy_for(env)
  # 10 frames/s (every other control step) is plenty and halves the file.
  with video.Recorder(path, fps=10, camera='top', height=240, width=240, every=2) as recorder:
    episode.run_episode(policy, env, [episode.Frames(recorder)], before_step=jump)
  if hasattr(policy, 'close'):
    policy.close()
  env.close()


def _display_name(method, controller, episodes):
  """`method`, with the wrappers its policy file records (e.g. 'stop at goal (0.5 m)'), and the
  episode count where it is not --episodes."""
  name = ' + '.join([method] + controller.wrappers())
  return name + (f' ({episodes} episodes/row)' if episodes != FLAGS.episodes else '')


def _controllers():
  """{method: controller} for --methods (default: every file in --pretrained, and the planner
  unless --planner_episodes is 0)."""
  files_by_method = registry.controllers()
  known = list(files_by_method) + [PLANNER]
  methods = FLAGS.methods or [m for m, name in files_by_method.items()
                              if os.path.isfile(os.path.join(FLAGS.pretrained, name))] + (
                                  [PLANNER] if FLAGS.planner_episodes else [])
  unknown = [m for m in methods if m not in known]
  if unknown:
    sys.exit(f'error: unknown methods {unknown}; valid methods: {known}.')
  if not methods:
    sys.exit(f'error: no policy files {list(files_by_method.values())} in {FLAGS.pretrained}, '
             'and --planner_episodes=0; train them with agents/run.py --task=goto '
             '--agent=METHOD (agents/README.md, "Generalising") or choose --methods.')
  if PLANNER in methods and not FLAGS.planner_episodes:
    sys.exit(f'error: --methods names {PLANNER} but --planner_episodes is 0.')
  paths = {m: os.path.join(FLAGS.pretrained, files_by_method[m]) for m in methods if m != PLANNER}
  missing = [p for p in paths.values() if not os.path.isfile(p)]
  if missing:
    sys.exit(f'error: missing policy files {missing} in {FLAGS.pretrained}; train them with '
             'agents/run.py --task=goto --agent=METHOD (agents/README.md, "Generalising") or choose '
             '--methods.')
  chosen = {m: comparison_controllers.FileController(path) for m, path in paths.items()}
  if PLANNER in methods:
    chosen[PLANNER] = comparison_controllers.PlannerController(
        FLAGS.mpc or '', comparison_controllers.planner_threads(FLAGS.workers))
    try:
      chosen[PLANNER].load()
    except ValueError as e:
      sys.exit(f'error: --mpc: {e}')
  return {m: chosen[m] for m in methods}


def main(argv):
  del argv
  chosen = _controllers()
  methods = list(chosen)
  rows = protocols.expand(FLAGS.rows or ['default'])
  unknown = [row for row in rows if row not in protocols.ALL_ROWS]
  if unknown:
    sys.exit(f'error: unknown rows {unknown}; the rows: {list(protocols.ALL_ROWS)}, or the '
             f'groups {list(protocols.GROUPS)}.')
  episodes = {m: FLAGS.planner_episodes if m == PLANNER else FLAGS.episodes for m in methods}
  names = {m: _display_name(m, chosen[m], episodes[m]) for m in methods}
  logs = {m: chosen[m].metadata().get('training_log') for m in methods}
  paths = {m: chosen[m].source for m in methods}
  store = measure.ResultStore(FLAGS.out, FLAGS.seed)
  results = {m: {} for m in methods}
  records = {m: {} for m in methods}
  digests = {m: chosen[m].digest for m in methods}
  if FLAGS.reuse:
    for method in methods:
      saved = store.saved(method, digests[method], episodes[method], rows)
      if saved is not None:
        results[method], records[method] = saved['rows'], saved['plot_records']
        print(f'{method}: reusing {store.path(method)}')
  # The planner's rows are the longest jobs: started first, they overlap the networks' rows.
  jobs = [(m, chosen[m], row, episodes[m], FLAGS.seed, FLAGS.domain)
          for m in sorted(methods, key=lambda m: m != PLANNER)
          for row in rows if row not in results[m]]
  started = time.time()
  with mp.get_context('spawn').Pool(FLAGS.workers) as pool:
    for done, (method, row, metrics, recs) in enumerate(pool.imap_unordered(measure.job, jobs), 1):
      results[method][row] = metrics
      records[method][row] = recs
      print(f'[{done}/{len(jobs)}] {method:>16} {row:<9} success '
            f'{measure.fmt(metrics.get("success_rate"), ".0%")}  '
            f'falls {metrics["fall_rate"]:.0%}  ({time.time() - started:.0f} s)', flush=True)
      if len(results[method]) == len(rows):  # Saved at once: a killed run keeps it.
        store.save(method, paths[method], digests[method], episodes[method], results[method],
                   records[method])
  # In the rows' order, whatever order the pool finished them in.
  results = {m: {row: results[m][row] for row in rows if row in results[m]} for m in methods}
  costs = {m: measure.runtime_cost(chosen[m], domain=FLAGS.domain) for m in methods}
  extra = {}
  try:
    primitive_paths = policies.primitive_paths(FLAGS.pretrained, primitives.PRIMITIVE_TASKS)
  except ValueError:
    primitive_paths = None
  if primitive_paths:
    reference = next(iter(primitive_paths.values()))
    extra['1 primitive, torch (load_policy)'] = measure.runtime_cost(reference, domain=FLAGS.domain)
    extra.update(measure.stacking_costs(primitive_paths, domain=FLAGS.domain))
  # The flat rows' table where any ran (it holds the costs), the terrain rows' where any ran.
  tables = [measure.table(results, costs, names)] if set(rows) & set(protocols.ROWS) else []
  tables.append(measure.terrain_table(results, costs, names))
  markdown = '\n\n'.join(table for table in tables if table)
  best = measure.best_goto_controller(results, exclude=(PLANNER,))
  if best is not None:
    markdown += (f'\n\nBest learned goto controller (the fewest falls over the goto rows among '
                 f'those within 2 points of the best mean success over them): {names[best]}.')
  if extra:
    markdown += '\n\nRuntime cost per control step for reference: ' + '; '.join(
        f'{label} {cost:.0f} us' for label, cost in extra.items()) + '.'
  costs.update(extra)
  print(markdown)
  os.makedirs(FLAGS.out, exist_ok=True)
  files.write_text(os.path.join(FLAGS.out, 'compare.md'), markdown + '\n')
  files.write_text(os.path.join(FLAGS.out, 'compare.json'), json.dumps(
      {'seed': FLAGS.seed, 'episodes_per_row': episodes, 'results': results,
       'cost_us_per_step': costs,
       'policies': {m: repository.recorded_path(p) for m, p in paths.items()}, 'names': names},
      indent=2) + '\n')
  for method in methods:
    store.save(method, paths[method], digests[method], episodes[method], results[method],
               records[method], costs[method])
  goal_radius = locogen_suite.GOAL_RADIUS
  # Each plot where its rows were run (--rows may leave them out).
  if 'compass' in rows:
    plots.plot_trajectories(records, FLAGS.out, goal_radius)
  if {'train', 'far'} & set(rows):
    far = dict(protocols.get('far').task_kwargs)['goal_distance']
    plots.plot_success_by_distance(records, FLAGS.out, held_out_from=far[0])
  if 'headings' in rows:
    plots.plot_headings(results, FLAGS.out)
  plots.plot_learning_curves(logs, FLAGS.out)
  if FLAGS.video and 'train' in rows:
    best = max(methods, key=lambda m: (results[m]['train'].get('success_rate', 0),
                                       -results[m]['train']['fall_rate']))
    record_video(chosen[best], os.path.join(FLAGS.out, 'goto_best.mp4'), FLAGS.seed, FLAGS.domain)
    print(f'video of {best}: {os.path.join(FLAGS.out, "goto_best.mp4")}')
  if FLAGS.switch_episodes and primitive_paths:  # OUT/switch.*: agents/comparison/switch.py.
    print(switch.write(switch.run(primitive_paths, FLAGS.switch_episodes, FLAGS.seed,
                                  domain=FLAGS.domain), FLAGS.out))
  elif FLAGS.switch_episodes:
    print(f'switch protocol skipped: the four primitives are not all in {FLAGS.pretrained}.')


if __name__ == '__main__':
  flags.DEFINE_list('methods', None, 'Controllers to compare (default: every registered one whose '
                    'file is in --pretrained).')
  flags.DEFINE_string('pretrained', PRETRAINED, 'Folder of the policy files.')
  flags.DEFINE_list('rows', None, 'Rows to run, or groups of them: default (the flat rows, '
                    'the default), terrain (rough_gentle, rough_hard, obstacles) or all.')
  flags.DEFINE_string('domain', 'locogen_ant', 'Domain whose goto task the rows run.')
  flags.DEFINE_integer('episodes', 100, 'Episodes per row (at least).', lower_bound=1)
  flags.DEFINE_integer('planner_episodes', 30, 'Episodes per row (at least) for the planner, '
                       'which plans at about 2x real time on 2 cores; 0 leaves it out.',
                       lower_bound=0)
  flags.DEFINE_string('mpc', None, 'Planner options for the mpc row, as NAME=VALUE,... (see '
                      'evaluate.py --mpc); default: its measured defaults.')
  flags.DEFINE_integer('seed', 0, 'Seed of the episodes.')
  flags.DEFINE_string('out', 'results', 'Folder for the table, JSON and plots.')
  flags.DEFINE_integer('workers', min(2, os.cpu_count() or 1), 'Processes.', lower_bound=1)
  flags.DEFINE_bool('video', True, 'Render the best controller to OUT/goto_best.mp4.')
  flags.DEFINE_integer('switch_episodes', 10, 'Episodes per ordered pair of primitives in the '
                       'switch protocol (walk 3 s with one, then 3 s with another; OUT/switch.*); '
                       '0: skip it.', lower_bound=0)
  flags.DEFINE_bool('reuse', False, 'Reuse OUT/methods/METHOD.json where it was made with the '
                    'same policy file (by SHA-256), seed and episode count.')
  app.run(main)
