r"""Evaluates a deterministic policy on a locogen task, and optionally records a video.

  python agents/evaluate.py --policy=walk_flat --task=goto [--episodes=20] [--seed=0] \
      [--task_kwargs='{"goal": [3, 2]}'] [--json=OUT] [--video=OUT.mp4] [--camera=tracking+top] \
      [--size=640x480]
  python agents/evaluate.py --policy=runs/walk_neg_y_ppo_s0/policy.pt
  python agents/evaluate.py --policy=mpc --task=goto [--mpc=horizon=0.5,num_samples=128]

`--policy` is a policy file, or the name of a pretrained controller (walk_flat, walk_pos_x, ...:
the files in agents/pretrained), which works from any folder; `python -m agents.evaluate` runs
this from any folder too. `--policy=mpc` is the sampling-based planner
(agents/methods/planner.py), built for the evaluation env; `--mpc` takes its options (or
`preset=NAME`), and its real-time factor joins the metrics.

It prints the metrics as the table that `run.py` ends with; `--json=OUT` writes them as JSON
too (`--json=-`: as JSON on stdout, instead of the table). `--video` records every episode, by
default from the tracking camera at 640x480, with the top camera's view of the goal inset on
goto; `--camera` takes a camera (tracking, overhead, top, or an id) or MAIN+INSET.

Metrics, averaged over episodes: return; speed along the commanded direction (m/s; for goto,
towards the goal); sideways drift (mean |speed across the command|, m/s); fall rate (episodes
ended by a fall). For goto also: success rate (final torso-to-goal distance <= the goal radius),
mean final distance, reach rate and mean time to first reach the goal (over the episodes that
reached it), and path efficiency (distance to cover / path walked until first reaching it).
"""

import contextlib
import json
import os
import re
import sys

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault('MUJOCO_GL', 'egl')

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np

import locogen_suite
from agents import checkpointing
from agents import files
from agents import policies
from agents import video as video_lib


def goal_metrics(positions, goal_distances, goal_radius, control_timestep):
  """Goto metrics of one episode from its torso path and distances to the goal.

  Args:
    positions: [T + 1, 2] torso (x, y), from the first observation to the last.
    goal_distances: [T + 1] torso-to-goal distance at the same times.
    goal_radius: Success radius.
    control_timestep: Seconds per step.

  Returns:
    success (final distance within the radius), final_distance, time_to_reach (seconds to the
    first time within the radius, None if never), path_efficiency (how much closer to the goal
    the ant got, divided by the length of the path it walked, both until it first reached the
    goal or else until the end: 1 for a straight line, 0 for no progress).
  """
  positions, goal_distances = np.asarray(positions), np.asarray(goal_distances)
  reached = np.flatnonzero(goal_distances <= goal_radius)
  end = reached[0] if reached.size else len(positions) - 1
  path_length = float(np.linalg.norm(np.diff(positions[:end + 1], axis=0), axis=1).sum())
  progress = float(goal_distances[0] - goal_distances[end])
  if path_length > 0:
    efficiency = min(1.0, max(0.0, progress / path_length))
  else:  # It did not move: perfect if it started at the goal.
    efficiency = 1.0 if reached.size else 0.0
  return {'success': bool(goal_distances[-1] <= goal_radius),
          'start_distance': float(goal_distances[0]),
          'final_distance': float(goal_distances[-1]),
          'time_to_reach': float(reached[0] * control_timestep) if reached.size else None,
          'path_efficiency': efficiency}


def run_episode(policy, env, recorder=None, before_step=None):
  """Runs one episode; returns its per-step trace and summary.

  `before_step(env, step_index)`, when given, runs before every step: it may move the goal.
  """
  timestep = env.reset()
  physics, task = env.physics, env.task
  has_goal = hasattr(task, 'success')
  total, speeds, drifts = 0.0, [], []
  positions = [physics.torso_position()[:2]]
  distances = [physics.goal_distance()] if has_goal else []
  if recorder is not None:
    recorder.add(physics)
  while not timestep.last():
    if before_step is not None:
      before_step(env, len(speeds))
      if has_goal:
        distances[-1] = physics.goal_distance()
      timestep = timestep._replace(observation=env.task.get_observation(physics))
    timestep = env.step(policy(timestep))
    total += timestep.reward
    along, across = task.command_velocity(physics)
    speeds.append(along)
    drifts.append(abs(across))
    positions.append(physics.torso_position()[:2])
    if has_goal:
      distances.append(physics.goal_distance())
    if recorder is not None:
      recorder.add(physics)
  result = {'return': total, 'speed': float(np.mean(speeds)), 'drift': float(np.mean(drifts)),
            'fell': bool(timestep.discount == 0 and not physics.diverged()),
            'diverged': bool(physics.diverged()), 'steps': len(speeds),
            'path': np.array(positions)}
  if has_goal:
    result['distances'] = np.array(distances)
    result.update(goal_metrics(positions, distances, task.goal_radius, env.control_timestep()))
  return result


def summarize(results):
  """Averages per-episode results into the metrics this module's docstring lists."""
  metrics = {'episodes': len(results),
             'mean_return': float(np.mean([r['return'] for r in results])),
             'mean_speed': float(np.mean([r['speed'] for r in results])),
             'mean_drift': float(np.mean([r['drift'] for r in results])),
             'fall_rate': float(np.mean([r['fell'] for r in results])),
             'divergence_rate': float(np.mean([r['diverged'] for r in results]))}
  if 'success' in results[0]:
    times = [r['time_to_reach'] for r in results if r['time_to_reach'] is not None]
    metrics.update(success_rate=float(np.mean([r['success'] for r in results])),
                   mean_final_distance=float(np.mean([r['final_distance'] for r in results])),
                   reach_rate=len(times) / len(results),
                   mean_time_to_reach=float(np.mean(times)) if times else None,
                   mean_path_efficiency=float(np.mean([r['path_efficiency'] for r in results])))
  return metrics


# Mesa's software renderer (EGL on a CPU) spends half of a frame on the shadow map: without it a
# 640x480 frame renders about twice as fast, and the floor's reflection still shows the gait.
_VIDEO_RENDER_FLAGS = {'shadow': False}


def evaluate(policy, task, task_kwargs=None, episodes=20, seed=0, domain='locogen_ant',
             video=None, make_policy=None, camera=None, size=(640, 480)):
  """Returns (metrics, per-episode results) of `policy` over `episodes` seeded episodes.

  `make_policy(env) -> policy`, when given, replaces `policy` with one built for the evaluation
  env, as a planner must be; it is closed afterwards, and its `stats()`, if any, join the metrics.
  `video`, a path, records every episode from `camera` (by default 'tracking', and on goto
  'tracking+top': see video.Recorder) at `size` (width, height) pixels.
  """
  env = locogen_suite.load(domain, task, task_kwargs=dict(task_kwargs or {}, random=seed))
  made = None
  try:
    made = make_policy(env) if make_policy is not None else None
    policy = made if made is not None else policy
    recorder = None
    if video:
      width, height = size
      recorder = video_lib.Recorder(
          video, fps=1 / env.control_timestep(), height=height, width=width,
          camera=camera or ('tracking+top' if task == 'goto' else 'tracking'),
          render_flags=_VIDEO_RENDER_FLAGS)
    with recorder or contextlib.nullcontext():
      results = [run_episode(policy, env, recorder) for _ in range(episodes)]
  finally:
    env.close()
    if hasattr(made, 'close'):
      made.close()
  metrics = summarize(results)
  if hasattr(made, 'stats'):
    metrics['policy_stats'] = made.stats()
  return metrics, results


def _text(value):
  """A metric as the table shows it: floats to 3 decimals, None as '-'."""
  if isinstance(value, float):
    return f'{value:.3f}'
  if isinstance(value, dict):
    return ', '.join(f'{key}={_text(item)}' for key, item in value.items()) or '-'
  return '-' if value is None else str(value)


def metrics_table(metrics, title):
  """The metrics as run.py and this module print them: `title`, then one line per metric."""
  return '\n'.join([title] + [f'  {key:>20}: {_text(value)}' for key, value in metrics.items()])


FLAGS = flags.FLAGS


def _mpc_factory(options_text):
  """`env -> planner policy` for --policy=mpc, with the --mpc options (checked here, up front)."""
  import agents  # pylint: disable=g-import-not-at-top
  from agents.methods import planner  # pylint: disable=g-import-not-at-top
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
    metrics, _ = evaluate(policy, task, task_kwargs, FLAGS.episodes, FLAGS.seed, video=FLAGS.video,
                          make_policy=make_policy, camera=FLAGS.camera, size=_size(FLAGS.size))
  except (ValueError, TypeError) as e:
    sys.exit(f'error: {e}')
  if FLAGS.json != '-':
    print(metrics_table(metrics, f'evaluation of {FLAGS.policy} on {task} (deterministic, '
                                 f'{FLAGS.episodes} episodes, seed {FLAGS.seed}):'))
    if FLAGS.video:
      print(f'video: {FLAGS.video}')
  metrics.update(task=task, task_kwargs=task_kwargs, seed=FLAGS.seed, policy=FLAGS.policy)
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
                      'agents/methods/planner.py).')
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
