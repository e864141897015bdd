r"""Throughput of BatchedEnvironment with 0, 1 and 2 worker processes: is the second core used?

  python benchmarks/batched_envs.py [--num_envs=64] [--steps=300] [--task=walk_pos_x]

For each worker count it steps the same environments with the same random actions and prints
environment steps/s, the speed-up over stepping them in this process, and the CPU time the
processes that own the environments used per second of wall time (about 2 when two cores are
busy; with 0 workers that is this process, which also waits on nothing else).
"""

import functools
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault('MUJOCO_GL', 'egl')

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np

from agents import environments
from agents import vector_env

flags.DEFINE_integer('num_envs', 64, 'Environments in the batch.')
flags.DEFINE_integer('steps', 300, 'Batched steps to time.')
flags.DEFINE_string('task', 'walk_pos_x', 'locogen_ant task.')
FLAGS = flags.FLAGS


def _process_cpu(unused_env):
  """Runs in the process that owns the environment: its pid and CPU seconds so far."""
  return os.getpid(), time.process_time()


def _workers_cpu(env):
  return sum(dict(env.call(_process_cpu)).values())


def measure(num_workers):
  factory = functools.partial(environments.make_environment, 'locogen_ant', FLAGS.task, {}, 0)
  actions = np.random.default_rng(0).normal(0, 0.3, (FLAGS.steps, FLAGS.num_envs, 8))
  with vector_env.BatchedEnvironment(factory, FLAGS.num_envs, num_workers) as env:
    env.reset()
    env.step(actions[0])  # Warm up.
    cpu_before, start = _workers_cpu(env), time.perf_counter()
    for action in actions:
      env.step(action)
    wall = time.perf_counter() - start
    cpu = _workers_cpu(env) - cpu_before
  return FLAGS.num_envs * FLAGS.steps / wall, cpu / wall


def main(argv):
  del argv
  print(f'{FLAGS.num_envs} x locogen_ant:{FLAGS.task}, {FLAGS.steps} batched steps, '
        f'{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}')
  print(f'{"workers":>8} {"steps/s":>10} {"speed-up":>9} {"env CPU s per wall s":>21}')
  baseline = None
  for workers in (0, 1, 2):
    rate, busy = measure(workers)
    baseline = baseline or rate
    print(f'{workers:>8} {rate:>10.0f} {rate / baseline:>8.2f}x {busy:>21.2f}')


if __name__ == '__main__':
  app.run(main)
