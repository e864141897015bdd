"""Times each task's `env.step` against raw `mujoco.mj_step` on the same model and states.

The ratio env/raw is the cost of everything an environment adds to the physics: action checks,
observations, rewards, termination, wrappers. Both sides must simulate the same states, since
contacts make a fallen Ant cheaper or dearer to step than an upright one. So each env block records
where its episodes start (the full integration state) and which actions it took, and the raw block
replays exactly those actions from exactly those states on a fresh `MjData` of the same `MjModel`
(data.ctrl[:] = action, then mj_step for the same substeps), then checks that it ended where the env
did. For dm_control tasks a third block replays them through the env's own `Physics.step`, which
splits the overhead between the physics wrapper and the task.

Blocks run env, physics, raw for one task, then the next task, round after round, so load from other
processes falls on all sides alike; the table reports medians over the rounds. Only stepping is
timed (by default as this thread's CPU time): resets and state restores are not.

Usage:
  python benchmarks/env_speed.py [--steps=1000] [--repeats=25] [--tasks=locogen_ant:walk,...]
"""

import os

# Nothing is rendered; EGL keeps dm_control's import from warning that there is no X display.
os.environ.setdefault('MUJOCO_GL', 'egl')

# pylint: disable=g-import-not-at-top,wrong-import-position
import dataclasses
from importlib import metadata
import platform
import statistics
import sys
import time

from absl import app
from absl import flags
from dm_control import suite
import mujoco
import numpy as np

# This checkout's suite, not whichever one the venv installed (a worktree's, say).
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import locogen_suite

_REFERENCE_TASKS = ('quadruped:walk', 'cartpole:swingup', 'point_mass:easy', 'gymnasium:Ant-v5')
_GYMNASIUM = 'gymnasium'
_TARGET_RATIO = 1.2  # From the issue: a locogen env.step may cost at most 1.2x its physics.
# Time, qpos, qvel, act, warm start, ctrl, mocap poses, applied forces: all of mjData that mj_step
# reads. A task that edits the model per episode (the terrain tasks' ground) has that part of the
# model restored before each episode's replay; another edit would show in replay err.
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION

_STEPS = flags.DEFINE_integer('steps', 1000, 'Control steps in each timed block.')
_REPEATS = flags.DEFINE_integer('repeats', 25, 'Timed rounds of blocks per task.')
_TASKS = flags.DEFINE_list(
    'tasks', [f'{domain}:{task}' for domain, task in locogen_suite.ALL_TASKS] +
    list(_REFERENCE_TASKS),
    'Tasks as domain:task of dm_control.suite (locogen tasks included), or gymnasium:ENV_ID.')
_ACTION_SCALE = flags.DEFINE_float(
    'action_scale', 1.0, 'Actions are uniform over this fraction of the action range, around its '
    'centre; 0 gives zero actions.')
_SEED = flags.DEFINE_integer('seed', 0, 'Seeds the tasks and the actions.')
_CLOCK = flags.DEFINE_enum(
    'clock', 'cpu', ['cpu', 'wall'], 'cpu: this thread\'s CPU time, which leaves out the time '
    'other processes hold the core; wall: elapsed time.')
_LEGEND = """
us: median time per control step of env.step (env), of the env's Physics.set_control + step alone
  (physics, dm_control only) and of data.ctrl[:] = action + mj_step (raw), on the same states.
extra us: median over the blocks of (env - raw) per step.
env/raw, physics/raw: median over the blocks of the time ratio; (min - max) of env/raw.
episodes: episode ends in the timed blocks (resets are not timed).
replay err: largest |difference| between the env's end states and the replays' (0: the replays
  simulated exactly the states the env did)."""

_CLOCKS = {'cpu': time.thread_time, 'wall': time.perf_counter}


def _get_state(model, data):
  state = np.empty(mujoco.mj_stateSize(model, _STATE))
  mujoco.mj_getState(model, data, state, _STATE)
  return state


@dataclasses.dataclass
class _Segment:
  """Steps within one episode: the state it starts from, its actions and where the env ended."""
  start_state: np.ndarray
  begin: int  # actions[begin:end] are this segment's.
  end: int
  end_state: np.ndarray
  episode_ended: bool
  ground: tuple = ()  # The model's ground in this episode (a terrain task draws it per episode).


# The model arrays a terrain task draws per episode (locogen_suite/terrain.py): a replay restores
# them, so that it steps on the episode's own ground.
_GROUND = ('hfield_data', 'geom_pos', 'geom_quat')


def _get_ground(model):
  return tuple(getattr(model, name).copy() for name in _GROUND)


def _set_ground(model, ground):
  for name, value in zip(_GROUND, ground):
    getattr(model, name)[:] = value


def _mismatch(model, data, segment):
  return float(np.max(np.abs(_get_state(model, data) - segment.end_state)))


class _Runner:
  """One task: its environment, and a separate `MjData` on the same model for the raw baseline."""

  def __init__(self, name, model, data, n_sub_steps, low, high, dtype):
    self.name = name
    self.model, self.data = model, data
    self.n_sub_steps = n_sub_steps
    self.raw_data = mujoco.MjData(model)
    self._low, self._high, self._dtype = low, high, dtype
    self._needs_reset = True

  def actions(self, rng, steps, scale):
    centre, half = (self._high + self._low) / 2, (self._high - self._low) / 2
    noise = rng.uniform(-1.0, 1.0, size=(steps, len(centre)))
    return (centre + scale * half * noise).astype(self._dtype)

  def run_env(self, actions, clock):
    """Steps the env through `actions`; returns the seconds spent stepping and the segments."""
    elapsed, segments, i = 0.0, [], 0
    while i < len(actions):
      if self._needs_reset:
        self._reset()
        self._needs_reset = False
      begin, start_state = i, _get_state(self.model, self.data)
      tic = clock()
      i, self._needs_reset = self._step_until_done(actions, begin)
      elapsed += clock() - tic
      segments.append(_Segment(start_state, begin, i, _get_state(self.model, self.data),
                               self._needs_reset, _get_ground(self.model)))
    return elapsed, segments

  def run_raw(self, actions, segments, clock):
    """Replays `segments` with mj_step; returns the seconds and the largest end-state mismatch."""
    model, data, n_sub_steps = self.model, self.raw_data, self.n_sub_steps
    ctrl, step = data.ctrl, mujoco.mj_step
    elapsed, mismatch = 0.0, 0.0
    for segment in segments:
      _set_ground(model, segment.ground)
      mujoco.mj_setState(model, data, segment.start_state, _STATE)
      tic = clock()
      for action in actions[segment.begin:segment.end]:
        ctrl[:] = action
        step(model, data, n_sub_steps)
      elapsed += clock() - tic
      mismatch = max(mismatch, _mismatch(model, data, segment))
    return elapsed, mismatch

  def run_physics(self, actions, segments, clock):
    """Replays `segments` through the env's own physics wrapper, if it has one, like run_raw."""
    del actions, segments, clock  # Only dm_control has a physics class to time on its own.

  def _reset(self):
    raise NotImplementedError

  def _step_until_done(self, actions, begin):
    """Steps from `actions[begin]` to the end or the episode's end: returns (next index, done)."""
    raise NotImplementedError


class _DmControlRunner(_Runner):
  """A dm_control.suite task (locogen's are registered there on import)."""

  def __init__(self, domain, task, seed):
    self.env = suite.load(domain, task, task_kwargs={'random': seed})
    physics = self.env.physics
    n_sub_steps = int(round(self.env.control_timestep() / physics.timestep()))
    spec = self.env.action_spec()
    super().__init__(f'{domain}:{task}', physics.model.ptr, physics.data.ptr, n_sub_steps,
                     spec.minimum, spec.maximum, spec.dtype)
    # The task's Physics class on its own data: what its `step` costs without the task.
    self._physics = physics.copy(share_model=True)

  def run_physics(self, actions, segments, clock):
    """Replays `segments` with the env's `Physics.set_control` and `Physics.step`."""
    physics, n_sub_steps = self._physics, self.n_sub_steps
    model, data = physics.model.ptr, physics.data.ptr
    set_control, step = physics.set_control, physics.step
    elapsed, mismatch = 0.0, 0.0
    for segment in segments:
      _set_ground(model, segment.ground)
      mujoco.mj_setState(model, data, segment.start_state, _STATE)
      # dm_control's step starts with mj_step2, so it needs mjData computed for the state, as the
      # env's is after a reset or a step.
      mujoco.mj_forward(model, data)
      tic = clock()
      for action in actions[segment.begin:segment.end]:
        set_control(action)
        step(n_sub_steps)
      elapsed += clock() - tic
      mismatch = max(mismatch, _mismatch(model, data, segment))
    return elapsed, mismatch

  def _reset(self):
    self.env.reset()

  def _step_until_done(self, actions, begin):
    step, i = self.env.step, begin
    for action in actions[begin:]:
      i += 1
      if step(action).last():
        return i, True
    return i, False


class _GymnasiumRunner(_Runner):
  """A gymnasium MuJoCo environment, made with gym.make and so with its standard wrappers."""

  def __init__(self, env_id, seed):
    import gymnasium  # Only when asked for: it is a reference, not a dependency.
    self.env = gymnasium.make(env_id)
    self._seed = seed
    base = self.env.unwrapped
    space = self.env.action_space
    super().__init__(f'{_GYMNASIUM}:{env_id}', base.model, base.data, base.frame_skip,
                     space.low.astype(np.float64), space.high.astype(np.float64), space.dtype)

  def _reset(self):
    # Seeds the first episode only, as gymnasium intends.
    self.env.reset(seed=self._seed)
    self._seed = None

  def _step_until_done(self, actions, begin):
    step, i = self.env.step, begin
    for action in actions[begin:]:
      i += 1
      _, _, terminated, truncated, _ = step(action)
      if terminated or truncated:
        return i, True
    return i, False


def _make_runner(name, seed):
  domain, sep, task = name.partition(':')
  if not sep:
    raise app.UsageError(f'Task {name!r} is not of the form domain:task.')
  if domain == _GYMNASIUM:
    return _GymnasiumRunner(task, seed)
  return _DmControlRunner(domain, task, seed)


def _ratios(env_times, raw_times):
  return [env / raw for env, raw in zip(env_times, raw_times)]


def _print_table(runners, results, steps):
  """Prints us/step for both sides, the median (min, max) of the per-pair ratios and more."""
  header = (f'{"task":<24} {"substeps":>8} {"env us":>7} {"physics us":>10} {"raw us":>7} '
            f'{"extra us":>8} {"env/raw":>8} {"(min - max)":>13} {"physics/raw":>11} '
            f'{"episodes":>8} {"replay err":>10}')
  print(header)
  print('-' * len(header))
  for runner in runners:
    result = results[runner.name]
    env, raw = result['env'], result['raw']
    ratios = _ratios(env, raw)
    env_us = 1e6 * statistics.median(env) / steps
    raw_us = 1e6 * statistics.median(raw) / steps
    extra_us = 1e6 * statistics.median([e - r for e, r in zip(env, raw)]) / steps
    spread = f'({min(ratios):.2f} - {max(ratios):.2f})'
    if result['physics']:
      physics_us = f'{1e6 * statistics.median(result["physics"]) / steps:.1f}'
      physics_ratio = f'{statistics.median(_ratios(result["physics"], raw)):.2f}x'
    else:
      physics_us = physics_ratio = '-'
    print(f'{runner.name:<24} {runner.n_sub_steps:>8} {env_us:>7.1f} {physics_us:>10} '
          f'{raw_us:>7.1f} {extra_us:>8.1f} {statistics.median(ratios):>7.2f}x {spread:>13} '
          f'{physics_ratio:>11} {sum(result["episodes"]):>8} {result["mismatch"]:>10.1g}')


def main(argv):
  del argv  # Unused.
  versions = ', '.join(f'{package} {metadata.version(package)}'
                       for package in ('mujoco', 'dm_control', 'gymnasium', 'numpy'))
  print(f'python {platform.python_version()}, {versions}')
  print(f'{_STEPS.value} steps per block, {_REPEATS.value} rounds, actions uniform at scale '
        f'{_ACTION_SCALE.value}, seed {_SEED.value}, {_CLOCK.value} clock, load average at start '
        f'{os.getloadavg()[0]:.2f}')
  runners = [_make_runner(name, _SEED.value) for name in _TASKS.value]
  rng = np.random.default_rng(_SEED.value)
  clock = _CLOCKS[_CLOCK.value]
  results = {runner.name: {'env': [], 'physics': [], 'raw': [], 'episodes': [], 'mismatch': 0.0}
             for runner in runners}
  # Repeat 0 warms caches and first-call allocations and is not counted.
  for repeat in range(_REPEATS.value + 1):
    for runner in runners:
      actions = runner.actions(rng, _STEPS.value, _ACTION_SCALE.value)
      env_time, segments = runner.run_env(actions, clock)
      physics = runner.run_physics(actions, segments, clock)
      raw_time, mismatch = runner.run_raw(actions, segments, clock)
      result = results[runner.name]
      result['mismatch'] = max(result['mismatch'], mismatch, physics[1] if physics else 0.0)
      if repeat:
        result['env'].append(env_time)
        result['raw'].append(raw_time)
        if physics:
          result['physics'].append(physics[0])
        result['episodes'].append(sum(segment.episode_ended for segment in segments))
  print(f'load average at end {os.getloadavg()[0]:.2f}\n')
  _print_table(runners, results, _STEPS.value)
  print(_LEGEND)
  locogen = {name: statistics.median(_ratios(result['env'], result['raw']))
             for name, result in results.items() if name.startswith('locogen_')}
  if locogen:
    worst = max(locogen, key=locogen.get)
    verdict = 'met' if locogen[worst] <= _TARGET_RATIO else 'NOT met'
    print(f'Target env/raw <= {_TARGET_RATIO}x for the locogen tasks: {verdict} (worst: {worst} '
          f'at {locogen[worst]:.2f}x).')


if __name__ == '__main__':
  app.run(main)
