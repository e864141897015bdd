"""Times the sampling-based planner against the raw `mujoco.rollout` limit, in one run.

Three measurements, interleaved round by round so that load from other processes falls on all of
them alike (the tables give medians over the rounds):
  1. rollout throughput (physics steps/s): the planner's rollouts (`Planner.plan`, its rollout
     part) against bare `mujoco.rollout.Rollout` calls on the same model, from the same state,
     on the planner's own last batch of controls (num_samples x horizon substeps), at 1 and 2
     threads;
  2. the planner's own overhead beyond its rollouts, per plan: sampling the knots and
     interpolating the splines, scoring the rollouts with the task's reward (cost), and the rest of
     the policy call;
  3. the real-time factor (simulated s per wall s) of each preset in closed loop: `mpc_policy` on
     a goto episode, for `--episode_seconds`; `policy` counts the policy's time, `loop` adds
     `env.step`. `bound` is what the rollout limit measured in the same round allows: the preset's
     physics steps per simulated second against the raw steps/s. `cpu` divides simulated time by
     the process' CPU time per thread: the factor on 2 cores of its own, which load from other
     processes does not lower (it assumes the 2 threads scale perfectly).

Timings are wall-clock: the planner is judged by wall time. On a shared machine they are noisy;
the ratios within a round (planner/raw) are what to read.

Usage:
  python benchmarks/planner_speed.py [--rounds=5] [--episode_seconds=3] \
      [--json=benchmarks/results/planner_speed.json]
"""

import os
import sys

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault('MUJOCO_GL', 'egl')

# pylint: disable=g-import-not-at-top,wrong-import-position
import json
import platform
import statistics
import time

from absl import app
from absl import flags
import mujoco
from mujoco import rollout as mj_rollout
import numpy as np

from agents.planning import planner as planner_lib
from agents.utils import files
import locogen_suite

_ROUNDS = flags.DEFINE_integer('rounds', 5, 'Interleaved rounds; tables give medians.')
_PLANS = flags.DEFINE_integer('plans', 20, 'Plans (or raw rollout calls) per timed block.')
_EPISODE_SECONDS = flags.DEFINE_float('episode_seconds', 3.0,
                                      'Simulated seconds per preset per round, in closed loop.')
_TASK = flags.DEFINE_string('task', 'goto', 'locogen_ant task to plan for.')
_JSON = flags.DEFINE_string('json', 'benchmarks/results/planner_speed.json', 'Results file.')
_THREADS = (1, 2)


def _start(task, seed=0, steps=20):
  """An env a few steps into an episode (planned, so the ant is mid-gait), and its planner."""
  env = locogen_suite.load('locogen_ant', task, task_kwargs={'random': seed})
  timestep = env.reset()
  policy = planner_lib.mpc_policy(env, nthread=2)
  for _ in range(steps):
    timestep = env.step(policy(timestep))
  policy.close()
  return env


def _raw_block(model, datas, pool, initial, warmstart, controls, plans):
  """Steps/s of bare rollout calls: the ceiling for any planner on this model and batch."""
  state = np.empty((controls.shape[0], controls.shape[1], initial.shape[1]))
  sensordata = np.empty((controls.shape[0], controls.shape[1], model.nsensordata))
  models = [model] * controls.shape[0]
  start = time.perf_counter()
  for _ in range(plans):
    pool.rollout(models, datas, initial, controls, control_spec=mujoco.mjtState.mjSTATE_CTRL,
                 skip_checks=True, nstep=controls.shape[1], initial_warmstart=warmstart,
                 state=state, sensordata=sensordata)
  return controls.shape[0] * controls.shape[1] * plans / (time.perf_counter() - start)


def _planner_block(env, planner, plans):
  """Replans from the same state `plans` times; returns steps/s of its rollouts, ms per plan."""
  goal = env.physics.goal_position() if env.task.COMMAND == 'goal' else None
  planner.reset()
  before = dict(planner.timings)
  start = time.perf_counter()
  for _ in range(plans):
    planner.plan(env.physics, goal)
  wall = time.perf_counter() - start
  spent = {name: planner.timings[name] - before[name] for name in before}
  steps = planner.config.num_samples * planner.steps * planner.substeps * plans
  other = wall - sum(spent.values())
  return {'rollout_steps_per_s': steps / spent['rollout'],
          'ms_per_plan': 1000 * wall / plans, 'ms_rollout': 1000 * spent['rollout'] / plans,
          'ms_sampling_and_splines': 1000 * spent['sampling'] / plans,
          'ms_cost': 1000 * spent['cost'] / plans, 'ms_other': 1000 * other / plans}


def _closed_loop(task, preset, seconds, seed):
  """Runs the preset's mpc_policy on a fresh episode; returns its stats."""
  env = locogen_suite.load('locogen_ant', task, task_kwargs={'random': seed})
  config = planner_lib.make_config(preset)
  with planner_lib.mpc_policy(env, preset=preset) as policy:
    timestep = env.reset()
    cpu = time.process_time()
    for _ in range(int(round(seconds / env.control_timestep()))):
      timestep = env.step(policy(timestep))
      if timestep.last():
        timestep = env.reset()
    cpu = time.process_time() - cpu
    stats = policy.stats()
  # CPU time of all the process' threads, shared over the cores it uses: the real-time factor it
  # would have on cores of its own (if the threads scaled perfectly). Other processes do not
  # inflate it, as they inflate wall time.
  stats['cpu_real_time_factor'] = stats['simulated_seconds'] / (cpu / max(config.nthread, 1))
  planner_steps = config.num_samples * round(config.horizon / env.control_timestep()) * round(
      env.control_timestep() / env.physics.model.opt.timestep)
  stats['physics_steps_per_simulated_s'] = planner_steps / (config.replan_every *
                                                           env.control_timestep())
  return stats


def _median(values):
  return statistics.median(values) if values else float('nan')


def main(argv):
  del argv
  config = planner_lib.PlannerConfig()
  env = _start(_TASK.value)
  model, data = env.physics.model.ptr, env.physics.data.ptr
  nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
  state = np.empty(nstate)
  mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
  planners, pools = {}, {}
  for threads in _THREADS:
    planners[threads] = planner_lib.Planner(env.physics, env.task, env.control_timestep(),
                                            planner_lib.make_config(nthread=threads))
    count = threads if threads > 1 else 0  # 1: on the calling thread, as the planner does.
    pools[threads] = (mj_rollout.Rollout(nthread=count),
                      [mujoco.MjData(model) for _ in range(max(count, 1))])
  nstep = planners[2].steps * planners[2].substeps
  initial = np.tile(state, (config.num_samples, 1))
  warmstart = np.tile(data.qacc_warmstart, (config.num_samples, 1))

  raw = {t: [] for t in _THREADS}
  planned = {t: [] for t in _THREADS}
  loops = {name: [] for name in planner_lib.PRESETS}
  bounds = {name: [] for name in planner_lib.PRESETS}
  for round_index in range(_ROUNDS.value + 1):  # Round 0 warms up and is not counted.
    for threads in _THREADS:
      pool, datas = pools[threads]
      plan = _planner_block(env, planners[threads], _PLANS.value)
      # The same work for both: the raw calls roll out the planner's last batch of controls.
      controls = planners[threads]._substep_controls.copy()  # pylint: disable=protected-access
      raw_rate = _raw_block(model, datas, pool, initial, warmstart, controls, _PLANS.value)
      if round_index:
        raw[threads].append(raw_rate)
        planned[threads].append(plan)
    for name in planner_lib.PRESETS:
      stats = _closed_loop(_TASK.value, name, _EPISODE_SECONDS.value, seed=round_index)
      if round_index:
        loops[name].append(stats)
        bounds[name].append(raw[2][-1] / stats['physics_steps_per_simulated_s'])
    print(f'round {round_index}/{_ROUNDS.value} done', file=sys.stderr, flush=True)
  for threads in _THREADS:
    planners[threads].close()
    pools[threads][0].close()

  results = {'task': _TASK.value, 'rounds': _ROUNDS.value, 'plans_per_block': _PLANS.value,
             'batch': {'num_samples': config.num_samples, 'nstep': nstep},
             'machine': {'cpus': os.cpu_count(), 'load_average': os.getloadavg(),
                         'processor': platform.processor() or platform.machine()},
             'versions': {'mujoco': mujoco.__version__, 'python': platform.python_version()},
             'throughput': {}, 'overhead_ms_per_plan': {}, 'presets': {}}
  print(f'Rollout throughput, {_TASK.value} model, {config.num_samples} x {nstep} steps a batch '
        f'(medians of {_ROUNDS.value} rounds; load average now '
        f'{os.getloadavg()[0]:.1f} on {os.cpu_count()} cpus):')
  print('threads | raw rollout steps/s | planner rollout steps/s | planner/raw | ms per plan')
  for threads in _THREADS:
    raw_rate = _median(raw[threads])
    plan_rate = _median([p['rollout_steps_per_s'] for p in planned[threads]])
    ms = _median([p['ms_per_plan'] for p in planned[threads]])
    results['throughput'][threads] = {'raw_steps_per_s': raw_rate,
                                      'planner_steps_per_s': plan_rate,
                                      'ratio': plan_rate / raw_rate, 'ms_per_plan': ms,
                                      'raw_min_max': [min(raw[threads]), max(raw[threads])]}
    print(f'{threads:7d} | {raw_rate:19,.0f} | {plan_rate:23,.0f} | {plan_rate / raw_rate:11.2f} '
          f'| {ms:.1f}')
  print('\nPlanner overhead beyond rollouts, ms per plan (2 threads):')
  for key in ('ms_rollout', 'ms_sampling_and_splines', 'ms_cost', 'ms_other'):
    value = _median([p[key] for p in planned[2]])
    results['overhead_ms_per_plan'][key] = value
    print(f'  {key:24s} {value:7.2f}')
  print('\nReal-time factor in closed loop (simulated s per wall s), by preset:')
  print('preset   | settings | policy | loop | bound (rollout limit) | cpu | ms per plan')
  for name, overrides in planner_lib.PRESETS.items():
    entry = {'settings': overrides,
             'real_time_factor': _median([s['real_time_factor'] for s in loops[name]]),
             'loop_real_time_factor': _median([s['loop_real_time_factor'] for s in loops[name]]),
             'bound_at_rollout_limit': _median(bounds[name]),
             'cpu_real_time_factor': _median([s['cpu_real_time_factor'] for s in loops[name]]),
             'ms_per_plan': _median([s['ms_per_plan'] for s in loops[name]])}
    results['presets'][name] = entry
    settings = ','.join(f'{k}={v}' for k, v in overrides.items()) or '(defaults)'
    print(f'{name:8s} | {settings} | {entry["real_time_factor"]:.2f} | '
          f'{entry["loop_real_time_factor"]:.2f} | {entry["bound_at_rollout_limit"]:.2f} | '
          f'{entry["cpu_real_time_factor"]:.2f} | {entry["ms_per_plan"]:.1f}')
  if _JSON.value:
    files.write_text(_JSON.value, json.dumps(results, indent=2) + '\n')
    print(f'\nwrote {_JSON.value}')


if __name__ == '__main__':
  app.run(main)
