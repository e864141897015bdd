r"""Records a pool of start states: full physics states of policies walking at speed.

  python -m agents.tools.start_states --out=start_states.npz [--policies=walk_pos_x,walk_neg_x,...]
      [--episodes=10] [--seconds=4] [--per_episode=3] [--min_speed=1.5] [--seed=0]

Each policy (a policy file or a pretrained name; by default the four primitives) runs
deterministic episodes of --seconds on the walk task its file names, from the usual random starts.
An episode has reached speed once its speed along the task's heading, averaged over 0.5 s, first
reaches --min_speed. --per_episode states are then drawn at random steps after that, leaving out
the last second before a fall, when the ant is already going down.

The pool is written atomically in the format of locogen_suite/start_states.py (`save`, `read`),
with the torso moved to x = y = 0, since nothing a walk task observes or rewards depends on where
it is: starts stay at the origin.
Walk tasks start from it with task_kwargs={'start_states': PATH, 'start_probability': 0.5}
(locogen_suite.locogen_ant.Walk, which sets each state exactly as recorded).
"""

import os
import sys
import time

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np

from agents import episode
from agents import policies
from agents.policies import primitives
from agents.utils import files
import locogen_suite
from locogen_suite import start_states

_SPEED_WINDOW = 0.5  # Seconds over which the speed that counts as reached is averaged.
_BEFORE_FALL = 1.0  # Seconds before a fall from which no state is kept: the ant is going down.
_KEYS = ('qpos', 'qvel', 'source', 'heading', 'time', 'speed')


def record_episode(policy, env, per_episode, min_speed, random):
  """Runs one episode; returns its recorded states as {key: [n, ...]} (n may be 0) and whether it
  fell and whether it reached speed."""
  velocity, ending = episode.CommandVelocity(), episode.Ending()
  states = episode.run_episode(policy, env, [velocity, ending, episode.States()])
  speeds, fell = velocity.speeds, ending.terminated
  dt = env.control_timestep()
  window = max(1, int(round(_SPEED_WINDOW / dt)))
  # The mean speed over the `window` steps up to each step (from step window - 1 on).
  mean = np.convolve(speeds, np.ones(window) / window, mode='valid')
  fast = np.flatnonzero(mean >= min_speed) + window - 1
  end = len(speeds) - int(round(_BEFORE_FALL / dt)) if fell else len(speeds)
  steps = np.arange(fast[0], end) if fast.size else np.arange(0)
  chosen = np.sort(random.choice(steps, min(per_episode, len(steps)), replace=False))
  qpos, qvel = states['qpos'][chosen], states['qvel'][chosen]  # Copies, not views.
  qpos[:, :2] = 0.0
  recorded = {'qpos': qpos, 'qvel': qvel, 'heading': np.full(len(chosen), env.task.heading),
              'time': (chosen + 1) * dt, 'speed': mean[chosen - window + 1]}
  return recorded, fell, bool(fast.size)


def record(policy_paths, episodes=10, seconds=4.0, per_episode=3, min_speed=1.5, seed=0,
           domain='locogen_ant', progress=print):
  """Records a pool from `{name: policy file}`; returns it as {key: array} (see the docstring).

  Each policy runs `episodes` episodes of `seconds` on the task its file names, which must be a
  walk task (one with a heading to be at speed along). Its environment and its draws of times
  are seeded with `seed`. `progress(line)` reports each policy's count.
  """
  parts, names = [], list(policy_paths)
  for index, (name, path) in enumerate(policy_paths.items()):
    started = time.time()
    policy = policies.load_policy(path)
    task = policy.metadata.get('task')
    if task not in locogen_suite.TASKS_BY_DOMAIN.get(domain, ()):
      raise ValueError(f'{path!r} names no task of {domain!r} it was trained on (it says '
                       f'{task!r}).')
    env = locogen_suite.load(domain, task, task_kwargs={'time_limit': seconds, 'random': seed})
    if env.task.COMMAND != 'heading':
      raise ValueError(f'{path!r} was trained on {task!r}; start states come from walk tasks.')
    random = np.random.RandomState([seed, index])
    count = falls = slow = 0
    for _ in range(episodes):
      recorded, fell, fast = record_episode(policy, env, per_episode, min_speed, random)
      recorded['source'] = np.full(len(recorded['qpos']), index, np.int64)
      parts.append(recorded)
      count, falls, slow = count + len(recorded['qpos']), falls + fell, slow + (not fast)
    env.close()
    progress(f'[{index + 1}/{len(names)}] {name}: {count} states from {episodes} episodes of '
             f'{seconds:g} s ({falls} fell, {slow} never reached {min_speed:g} m/s; '
             f'{time.time() - started:.1f} s)')
  pool = {key: np.concatenate([p[key] for p in parts]) for key in _KEYS}
  if not len(pool['qpos']):
    raise ValueError(f'No episode reached {min_speed:g} m/s: no states to record.')
  pool['sources'] = np.array(names)  # A fixed-width string array: it needs no pickle.
  return pool


FLAGS = flags.FLAGS


def main(argv):
  del argv
  import torch  # pylint: disable=g-import-not-at-top
  torch.set_num_threads(1)  # Small networks: more threads only contend with other jobs.
  try:
    if FLAGS.policies:
      paths = {name: policies.resolve(name) for name in FLAGS.policies}
    else:
      paths = policies.primitive_paths(FLAGS.pretrained, primitives.PRIMITIVE_TASKS)
    pool = record(paths, FLAGS.episodes, FLAGS.seconds, FLAGS.per_episode, FLAGS.min_speed,
                  FLAGS.seed, FLAGS.domain)
  except ValueError as e:  # A CheckpointError is a ValueError too.
    sys.exit(f'error: {e}')
  with files.atomic_path(FLAGS.out) as temporary:  # Nothing half-written is left at --out.
    start_states.save(temporary, pool)
  print(f'{len(pool["qpos"])} start states from {len(paths)} policies: {FLAGS.out}')


if __name__ == '__main__':
  flags.DEFINE_string('out', None, 'The pool file to write (.npz).', required=True)
  flags.DEFINE_list('policies', None, 'Policy files or pretrained names to record; default the '
                    'four primitives in --pretrained.')
  flags.DEFINE_string('pretrained', os.path.join(os.path.dirname(os.path.dirname(
      os.path.abspath(__file__))), 'pretrained'), 'Folder of the primitives.')
  flags.DEFINE_string('domain', 'locogen_ant', 'Domain of the walk tasks.')
  flags.DEFINE_integer('episodes', 10, 'Episodes per policy.', lower_bound=1)
  flags.DEFINE_float('seconds', 4.0, 'Length of each episode (s).', lower_bound=0.1)
  flags.DEFINE_integer('per_episode', 3, 'States drawn per episode.', lower_bound=1)
  flags.DEFINE_float('min_speed', 1.5, 'Speed (m/s, a 0.5 s mean along the heading) from which '
                     'on states are drawn; the primitives walk at about 1.9.')
  flags.DEFINE_integer('seed', 0, 'Seed of the episodes and of the drawn times.')
  app.run(main)
