r"""Evaluates a deterministic policy on a locogen task, and optionally records a video.

  python agents/evaluate.py --policy=walk_flat --task=goto [--episodes=20] [--seed=0] \
      [--task_kwargs='{"goal": [3, 2]}'] [--json=OUT] [--video=OUT.mp4] [--camera=tracking+top] \
      [--size=640x480]
  python agents/evaluate.py --policy=runs/walk_neg_y_ppo_s0/policy.pt
  python agents/evaluate.py --policy=mpc --task=goto [--mpc=horizon=0.5,num_samples=128]

`--policy` is a policy file, or the name of a pretrained controller (walk_flat, walk_pos_x, ...:
the files in agents/pretrained), which works from any folder; `python -m agents.evaluate` runs
this from any folder too. `--policy=mpc` is the sampling-based planner
(agents/planning/planner.py), built for the evaluation env; `--mpc` takes its options (or
`preset=NAME`), and its real-time factor joins the metrics.

It prints the metrics as the table that `run.py` ends with; `--json=OUT` writes them as JSON
too (`--json=-`: as JSON on stdout, instead of the table). `--video` records every episode, by
default from the tracking camera at 640x480, with the top camera's view of the goal inset on
goto; `--camera` takes a camera (tracking, overhead, top, or an id) or MAIN+INSET.

The episodes and metrics are `agents.episode.evaluate`'s (its `summarize` says what each
metric means): return, speed and drift along the command, fall rate and, on goto, success, time
to reach and path efficiency. This module is its command line only.
"""

import json
import os
import re
import sys

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault('MUJOCO_GL', 'egl')

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags

from agents import episode
from agents import policies
from agents.utils import checkpointing
from agents.utils import files
from agents.utils import repository

FLAGS = flags.FLAGS


def _mpc_factory(options_text):
  """`env -> planner policy` for --policy=mpc, with the --mpc options (checked here, up front)."""
  import agents  # pylint: disable=g-import-not-at-top
  from agents.planning import planner  # pylint: disable=g-import-not-at-top
  options = planner.parse_options(options_text)
  planner.make_config(**options)  # Reports a bad option before any env is built.
  return lambda env: agents.mpc_policy(env, verbose=True, report_every=30.0, **options)


def _size(text):
  """(width, height) from 'WIDTHxHEIGHT', or None."""
  match = re.fullmatch(r'(\d+)x(\d+)', text or '')
  return (int(match[1]), int(match[2])) if match and int(match[1]) and int(match[2]) else None


def main(argv):
  del argv
  make_policy = None
  try:
    if FLAGS.policy == 'mpc':
      policy, make_policy = None, _mpc_factory(FLAGS.mpc)
    else:
      policy = policies.load_policy(policies.resolve(FLAGS.policy))
  except (checkpointing.CheckpointError, ValueError) as e:
    sys.exit(f'error: {e}')
  if policy is None and not FLAGS.task:
    sys.exit('error: --policy=mpc needs --task.')
  task = FLAGS.task or policy.metadata.get('task')
  if task is None:
    sys.exit('error: the policy file names no task; pass --task.')
  try:
    task_kwargs = json.loads(FLAGS.task_kwargs) if FLAGS.task_kwargs else {}
    if not isinstance(task_kwargs, dict):
      raise ValueError('--task_kwargs must be a JSON object, such as {"heading": 0.5}.')
    metrics, _ = episode.evaluate(
        policy, task, task_kwargs, FLAGS.episodes, FLAGS.seed, video=FLAGS.video,
        make_policy=make_policy, camera=FLAGS.camera, size=_size(FLAGS.size))
  except (ValueError, TypeError) as e:
    sys.exit(f'error: {e}')
  if FLAGS.json != '-':
    print(episode.metrics_table(
        metrics, f'evaluation of {FLAGS.policy} on {task} (deterministic, {FLAGS.episodes} '
        f'episodes, seed {FLAGS.seed}):'))
    if FLAGS.video:
      print(f'video: {FLAGS.video}')
  metrics.update(task=task, task_kwargs=task_kwargs, seed=FLAGS.seed,
                 policy=repository.recorded_path(FLAGS.policy))
  if make_policy is not None:
    metrics['mpc'] = FLAGS.mpc or ''
  if FLAGS.json == '-':
    print(json.dumps(metrics, indent=2))
  elif FLAGS.json:
    files.write_text(FLAGS.json, json.dumps(metrics, indent=2) + '\n')


if __name__ == '__main__':
  flags.DEFINE_string('policy', None, 'A policy file (policy.pt), the name of a pretrained '
                      'controller in agents/pretrained (walk_flat, walk_pos_x, goto_steer, ...), '
                      'or mpc for the sampling-based planner.', required=True)
  flags.DEFINE_string('mpc', None, 'With --policy=mpc: planner options as NAME=VALUE,... such as '
                      'horizon=0.5,num_samples=128 or preset=responsive (see '
                      'agents/planning/planner.py).')
  flags.DEFINE_string('task', None, 'Task; defaults to the one the policy was trained on.')
  flags.DEFINE_string('task_kwargs', None, 'JSON object of task arguments.')
  flags.DEFINE_integer('episodes', 20, 'Episodes to run.', lower_bound=1)
  flags.DEFINE_integer('seed', 0, 'Seed of the evaluation episodes.')
  flags.DEFINE_string('json', None, 'Also write the metrics to this JSON file (-: print them as '
                      'JSON instead of the table).')
  flags.DEFINE_string('video', None, 'Write a video (.mp4 or .gif) of all episodes here.')
  flags.DEFINE_string('camera', None, 'Camera of the video: tracking, overhead, top or an id, or '
                      'MAIN+INSET; default tracking, and tracking+top on goto.')
  flags.DEFINE_string('size', '640x480', 'Video frame size, WIDTHxHEIGHT.')
  flags.register_validator('size', lambda text: _size(text) is not None,
                           '--size must be WIDTHxHEIGHT in pixels, such as 640x480.')
  app.run(main)
