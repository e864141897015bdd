r"""Throughput of the batched environments against raw physics: is the second core used, and
what do the batches cost beyond MuJoCo?

  python benchmarks/batched_envs.py [--num_envs=64] [--steps=300] [--task=walk_pos_x] [--rounds=3]

It steps the same environments with the same random actions in `BatchedEnvironment` with 0, 1
and 2 worker processes and in `RolloutEnvironment` (agents/envs/rollout_env.py) on 1 and 2 threads.
Step by step in turn with the latter, it times raw `mujoco.rollout` on a persistent pool of as
many threads, stepping the same states (warm starts included) with the same controls: the
physics alone. It prints environment steps/s (the median of `--rounds` rounds), the speed-up over
stepping in this process, the share of raw rollout on as many cores, and, for the worker
processes, the CPU time they used per second of wall time (about 2 when two cores are busy).
"""

import functools
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault('MUJOCO_GL', 'egl')

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import mujoco
from mujoco import rollout
import numpy as np

from agents.envs import environments
from agents.envs import rollout_env
from agents.envs import vector_env

flags.DEFINE_integer('num_envs', 64, 'Environments in the batch.')
flags.DEFINE_integer('steps', 300, 'Batched steps to time.')
flags.DEFINE_string('task', 'walk_pos_x', 'locogen_ant task.')
flags.DEFINE_integer('rounds', 3, 'Interleaved rounds; each figure is their median.')
FLAGS = flags.FLAGS


def _process_cpu(unused_env):
  """Runs in the process that owns the environment: its pid and CPU seconds so far."""
  return os.getpid(), time.process_time()


def _workers_cpu(env):
  return sum(dict(env.call(_process_cpu)).values())


def _physics_state(env):
  """The environment's full physics state and solver warm start, for a raw rollout."""
  physics = env.physics
  state = np.empty(mujoco.mj_stateSize(physics.model.ptr, mujoco.mjtState.mjSTATE_FULLPHYSICS))
  mujoco.mj_getState(physics.model.ptr, physics.data.ptr, state,
                     mujoco.mjtState.mjSTATE_FULLPHYSICS)
  return state, physics.data.qacc_warmstart.copy()


def _factory():
  return functools.partial(environments.make_environment, 'locogen_ant', FLAGS.task, {}, 0)


def _actions():
  return np.random.default_rng(0).normal(0, 0.3, (FLAGS.steps, FLAGS.num_envs, 8))


def measure_workers(num_workers):
  actions = _actions()
  with vector_env.batched(_factory(), FLAGS.num_envs, num_workers) as env:
    env.reset()
    env.step(actions[0])  # Warm up.
    cpu_before, start = _workers_cpu(env), time.perf_counter()
    for action in actions:
      env.step(action)
    wall = time.perf_counter() - start
    cpu = _workers_cpu(env) - cpu_before
  return FLAGS.num_envs * FLAGS.steps / wall, cpu / wall


def measure_rollout(num_threads):
  """Steps/s of RolloutEnvironment and of raw mujoco.rollout, timed step by step in turn.

  Before each step, the states the batch holds (and their warm starts) are read out, untimed; the
  environment's step is timed, then a raw rollout of those states with the same controls, 5
  substeps each: the physics alone, at the same moment and so under the same load.
  """
  substeps = 5
  actions = _actions()
  env_seconds = raw_seconds = 0.0
  with rollout_env.RolloutEnvironment(_factory(), FLAGS.num_envs, num_threads) as env, \
       rollout.Rollout(nthread=num_threads if num_threads > 1 else 0) as pool:
    model = env.call(lambda e: e.physics.model.ptr)[0]
    datas = [mujoco.MjData(model) for _ in range(num_threads)]
    models = [model] * FLAGS.num_envs
    out = np.empty((FLAGS.num_envs, substeps,
                    mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    sensordata = np.empty((FLAGS.num_envs, substeps, model.nsensordata))
    env.reset()
    env.step(actions[0])  # Warm up.
    for action in actions:
      states = env.call(_physics_state)
      initial = np.array([state for state, _ in states])
      warmstart = np.array([warm for _, warm in states])
      controls = np.repeat(np.clip(action, -1, 1)[:, None], substeps, 1)
      start = time.perf_counter()
      env.step(action)
      middle = time.perf_counter()
      pool.rollout(models, datas, initial, controls, skip_checks=True, nstep=substeps,
                   initial_warmstart=warmstart, state=out, sensordata=sensordata)
      raw_seconds += time.perf_counter() - middle
      env_seconds += middle - start
  steps = FLAGS.num_envs * FLAGS.steps
  return steps / env_seconds, steps / raw_seconds


def main(argv):
  del argv
  probe = _factory()(0)
  print(f'{FLAGS.num_envs} x locogen_ant:{FLAGS.task}, {FLAGS.steps} batched steps, '
        f'{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}, median of '
        f'{FLAGS.rounds} rounds; rollout_env: {rollout_env.unsupported(probe) or "supported"}')
  rows = [('BatchedEnvironment', 'workers', n) for n in (0, 1, 2)] + [
      ('RolloutEnvironment', 'threads', n) for n in (1, 2)] + [
          ('raw mujoco.rollout', 'threads', n) for n in (1, 2)]
  rates, busy = {row: [] for row in rows}, {}
  for _ in range(FLAGS.rounds):
    for workers in (0, 1, 2):
      rate, busy[rows[workers]] = measure_workers(workers)
      rates[rows[workers]].append(rate)
    for threads in (1, 2):
      env_rate, raw_rate = measure_rollout(threads)
      rates[('RolloutEnvironment', 'threads', threads)].append(env_rate)
      rates[('raw mujoco.rollout', 'threads', threads)].append(raw_rate)
  median = {row: float(np.median(values)) for row, values in rates.items()}
  baseline = median[rows[0]]
  print(f'{"":<20} {"":>10} {"steps/s":>9} {"speed-up":>9} {"of raw":>7} '
        f'{"env CPU s per wall s":>21}')
  for row in rows:
    kind, unit, n = row
    raw = median[('raw mujoco.rollout', 'threads', max(1, n))]
    cpu = f'{busy[row]:.2f}' if row in busy else ''
    print(f'{kind:<20} {n} {unit:<8} {median[row]:>9.0f} {median[row] / baseline:>8.2f}x '
          f'{median[row] / raw:>7.0%} {cpu:>21}')
  print(f'load average at the end {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
  app.run(main)
