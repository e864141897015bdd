"""Soak test: many random-action steps over every locogen task, each step checked.

Every step must return finite observations of the specified shapes, a finite reward in [0, 1] and a
discount of 0 or 1, and must not raise PhysicsError; every reset must return finite observations.
Episodes go to whichever task has had the fewest steps so far, so the steps split evenly. The run
counts episodes, falls (discount 0 with the Ant fallen), divergences (discount 0 with
`physics.diverged()`) and time limits, and follows the process's resident memory: a leak of even a
few bytes a step shows over a million steps.

Exits with status 1 if any check fails, if any episode diverges (more than --max_divergences) or if
resident memory grows by more than --max_rss_growth_mib after the warm-up.

Usage:
  python benchmarks/soak.py [--steps=1000000]
"""

import os

# Nothing is rendered; EGL keeps dm_control's import from warning that there is no X display.
os.environ.setdefault('MUJOCO_GL', 'egl')

# pylint: disable=g-import-not-at-top,wrong-import-position
import collections
import math
import resource
import sys
import time

from absl import app
from absl import flags
from dm_control import suite
from dm_control.rl import control
import numpy as np

# This checkout's suite, not whichever one the venv installed (a worktree's, say).
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import locogen_suite

_STEPS = flags.DEFINE_integer('steps', 1_000_000, 'Environment steps in all, over all tasks.')
_WARMUP_STEPS = flags.DEFINE_integer(
    'warmup_steps', 50_000, 'Steps after which memory should stop growing: the baseline for the '
    'leak check.')
_LOG_EVERY = flags.DEFINE_integer('log_every', 50_000, 'Steps between progress lines.')
_SEED = flags.DEFINE_integer('seed', 0, 'Seeds the tasks and the actions.')
_MAX_RSS_GROWTH_MIB = flags.DEFINE_float(
    'max_rss_growth_mib', 16.0, 'Largest allowed growth of resident memory from the end of the '
    'warm-up to the end of the run.')
_MAX_DIVERGENCES = flags.DEFINE_integer(
    'max_divergences', 0, 'Episodes that may end in a divergence before the soak fails.')

_ACTION_CHUNK = 256  # Random actions are drawn this many at a time: one draw per step is slower.
_MAX_REPORTED = 20  # Failures printed in full; the rest are only counted.


def _rss_bytes():
  """Returns the resident set size now (ru_maxrss would give only the peak)."""
  with open('/proc/self/statm') as statm:
    return int(statm.read().split()[1]) * os.sysconf('SC_PAGE_SIZE')


def _peak_rss_bytes():
  return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux reports KiB.


def _mib(num_bytes):
  return num_bytes / 2**20


class _Checker:
  """Checks time steps against an environment's specs and records what fails."""

  def __init__(self):
    self.failures = collections.Counter()
    self._reported = 0

  def fail(self, kind, task, step, detail):
    self.failures[kind] += 1
    if self._reported < _MAX_REPORTED:
      self._reported += 1
      print(f'FAIL {kind}: {task} at step {step}: {detail}', flush=True)

  def check(self, task, step, timestep, spec):
    """Checks a time step from env.step (or env.reset: FIRST); returns False if it failed."""
    ok = True
    observation = timestep.observation
    if observation.keys() != spec.keys():
      self.fail('observation keys', task, step, f'{list(observation)} != {list(spec)}')
      return False
    # One concatenation makes the common all-finite case one check instead of one per entry.
    if not np.isfinite(np.concatenate([np.ravel(value) for value in observation.values()])).all():
      bad = [name for name, value in observation.items() if not np.isfinite(value).all()]
      self.fail('non-finite observation', task, step, f'in {bad}')
      ok = False
    for name, value in observation.items():
      if np.shape(value) != spec[name].shape:
        self.fail('observation shape', task, step,
                  f'{name} has shape {np.shape(value)}, expected {spec[name].shape}')
        ok = False
    if timestep.first():
      if timestep.reward is not None or timestep.discount is not None:
        self.fail('first step', task, step, f'reward {timestep.reward!r} and discount '
                  f'{timestep.discount!r}, expected None')
        ok = False
      return ok
    reward = timestep.reward
    if reward is None or not math.isfinite(reward) or not 0.0 <= reward <= 1.0:
      self.fail('reward', task, step, f'reward {reward!r} is not finite in [0, 1]')
      ok = False
    if timestep.discount not in (0.0, 1.0) or (timestep.mid() and timestep.discount != 1.0):
      self.fail('step type or discount', task, step,
                f'{timestep.step_type} with discount {timestep.discount!r}')
      ok = False
    return ok


class _TaskStats:
  """Counts for one task."""

  def __init__(self):
    self.steps = self.episodes = self.falls = self.divergences = self.time_limits = 0
    self.reward_sum = 0.0


def _progress(total, steps, interval_steps, interval_seconds, elapsed, stats, checker):
  episodes = sum(s.episodes for s in stats.values())
  falls = sum(s.falls for s in stats.values())
  divergences = sum(s.divergences for s in stats.values())
  print(f'{total:>9,}/{steps:,} steps  {interval_steps / interval_seconds:>7,.0f} steps/s '
        f'(overall {total / elapsed:,.0f})  episodes {episodes:,}  falls {falls:,}  '
        f'divergences {divergences}  failures {sum(checker.failures.values())}  '
        f'RSS {_mib(_rss_bytes()):.1f} MiB', flush=True)


def main(argv):
  del argv  # Unused.
  rss_start = _rss_bytes()
  names = [f'{domain}:{task}' for domain, task in locogen_suite.ALL_TASKS]
  envs = {name: suite.load(*name.split(':'), task_kwargs={'random': _SEED.value + i})
          for i, name in enumerate(names)}
  specs = {name: env.observation_spec() for name, env in envs.items()}
  rss_loaded = _rss_bytes()
  rng = np.random.default_rng(_SEED.value)
  stats = {name: _TaskStats() for name in names}
  checker = _Checker()
  steps = _STEPS.value
  print(f'Soak: {steps:,} random-action steps over {len(names)} tasks: {", ".join(names)}')
  print(f'RSS at start {_mib(rss_start):.1f} MiB, with the environments loaded '
        f'{_mib(rss_loaded):.1f} MiB', flush=True)

  total = 0
  rss_warm = None
  start = last_log = time.perf_counter()
  last_total = 0
  while total < steps:
    # The task with the fewest steps so far runs next, which keeps the split even.
    name = min(names, key=lambda n: stats[n].steps)
    env, task_stats = envs[name], stats[name]
    checker.check(name, total, env.reset(), specs[name])
    task_stats.episodes += 1
    timestep = None
    while total < steps and (timestep is None or not timestep.last()):
      actions = rng.uniform(-1.0, 1.0, size=(_ACTION_CHUNK,) + env.action_spec().shape)
      for action in actions:
        try:
          timestep = env.step(action)
        except control.PhysicsError as error:
          checker.fail('PhysicsError', name, total, error)
          timestep = None
          break
        total += 1
        task_stats.steps += 1
        if checker.check(name, total, timestep, specs[name]):
          task_stats.reward_sum += timestep.reward
        if total == _WARMUP_STEPS.value:
          rss_warm = _rss_bytes()
        if total % _LOG_EVERY.value == 0:
          now = time.perf_counter()
          _progress(total, steps, total - last_total, now - last_log, now - start, stats, checker)
          last_log, last_total = now, total
        if timestep.last() or total >= steps:
          break
      if timestep is None:
        break  # PhysicsError: start a new episode.
    if timestep is not None and timestep.last():
      if timestep.discount == 1.0:
        task_stats.time_limits += 1
      elif env.physics.diverged():
        task_stats.divergences += 1
      elif env.physics.has_fallen():
        task_stats.falls += 1
      else:
        checker.fail('termination', name, total, 'discount 0 without a fall or a divergence')
  elapsed = time.perf_counter() - start
  rss_end = _rss_bytes()
  if rss_warm is None:  # A run shorter than the warm-up.
    rss_warm = rss_loaded

  print(f'\nDone: {total:,} steps in {elapsed:.1f} s ({total / elapsed:,.0f} steps/s, checks '
        'included)\n')
  header = (f'{"task":<24} {"steps":>9} {"episodes":>8} {"falls":>6} {"time limits":>11} '
            f'{"diverged":>8} {"mean reward":>11} {"mean length":>11}')
  print(header)
  print('-' * len(header))
  for name in names + ['all']:
    group = list(stats.values()) if name == 'all' else [stats[name]]
    task_steps = sum(s.steps for s in group)
    episodes = sum(s.episodes for s in group)
    print(f'{name:<24} {task_steps:>9,} {episodes:>8,} {sum(s.falls for s in group):>6,} '
          f'{sum(s.time_limits for s in group):>11,} {sum(s.divergences for s in group):>8} '
          f'{sum(s.reward_sum for s in group) / max(task_steps, 1):>11.3f} '
          f'{task_steps / max(episodes, 1):>11.1f}')
  growth = _mib(rss_end - rss_warm)
  print(f'\nMemory (RSS): start {_mib(rss_start):.1f} MiB, environments loaded '
        f'{_mib(rss_loaded):.1f} MiB, after {min(_WARMUP_STEPS.value, total):,} warm-up steps '
        f'{_mib(rss_warm):.1f} MiB, end {_mib(rss_end):.1f} MiB, peak '
        f'{_mib(_peak_rss_bytes()):.1f} MiB; growth after warm-up {growth:+.2f} MiB '
        f'({(rss_end - rss_warm) / max(total - _WARMUP_STEPS.value, 1):+.2f} bytes/step).')

  problems = [f'{count} x {kind}' for kind, count in sorted(checker.failures.items())]
  divergences = sum(s.divergences for s in stats.values())
  episodes = sum(s.episodes for s in stats.values())
  if divergences > _MAX_DIVERGENCES.value:
    problems.append(f'{divergences} divergences (at most {_MAX_DIVERGENCES.value} allowed)')
  if growth > _MAX_RSS_GROWTH_MIB.value:
    problems.append(f'RSS grew {growth:.1f} MiB after warm-up (at most '
                    f'{_MAX_RSS_GROWTH_MIB.value} allowed)')
  if problems:
    print('SOAK FAILED: ' + '; '.join(problems))
    sys.exit(1)
  print(f'SOAK PASSED: {total:,} steps and {episodes:,} resets, each with finite observations of '
        f'the right shapes; every step with a finite reward in [0, 1] and no PhysicsError; '
        f'{divergences} divergences; memory flat.')


if __name__ == '__main__':
  app.run(main)
