r"""Acting on Ray actors against local worker processes, in one run, and what one learner needs.

  python benchmarks/ray_actors.py [--num_envs=16] [--steps=2000] [--rounds=4] [--task=walk]
      [--workers=0,1,2] [--actors=1,2] [--ray_address=]

1. Steps/s of the same `--num_envs` environments of locogen_ant:TASK with the same random
   actions, in this process (0 workers), on local worker processes (`BatchedEnvironment`) and on
   Ray actors (`RayBatchedEnvironment`), each timed in `--rounds` blocks of `--steps / --rounds`
   batched steps, interleaved so that load from other processes falls on all alike (medians of
   the blocks). The ratio is against local workers with the most processes, the default of
   run.py here; the overhead is a Ray batch step's extra milliseconds over local workers with as
   many processes, and `round trip` a batch call that steps nothing.
2. PPO's own costs per batch step, measured on the same batch: the policy choosing the actions,
   and one update (PPO's defaults, the run.py preset's network) spread over its rollout.
3. From these, how many actors keep one learner busy, and the steps/s the loop of run.py would
   reach with more actors; the assumptions are printed with the figures.

Ray starts locally with enough CPUs for every actor at once (they are logical: idle actors use no
core), unless `--ray_address` joins a cluster.
"""

import functools
import os
import statistics
import sys
import time

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault('MUJOCO_GL', 'egl')

# pylint: disable=g-import-not-at-top,wrong-import-position
from absl import app
from absl import flags
import numpy as np
import torch

from agents import adders
from agents import environment_loop
from agents import experiments
from agents import registry
from agents.envs import environments
from agents.envs import ray_env
from agents.envs import vector_env
from agents.experiments import training
from agents.learners import ppo

flags.DEFINE_integer('num_envs', 16, 'Environments in the batch.')
flags.DEFINE_integer('steps', 2000, 'Batched steps timed for each setting, over all rounds.')
flags.DEFINE_integer('rounds', 4, 'Interleaved blocks per setting.')
flags.DEFINE_string('task', 'walk', 'locogen_ant task.')
flags.DEFINE_list('workers', ['0', '1', '2'], 'Local worker-process counts to time.')
flags.DEFINE_list('actors', ['1', '2'], 'Ray actor counts to time.')
flags.DEFINE_string('ray_address', '', "Ray cluster to join ('auto'); default a local Ray.")
flags.DEFINE_integer('round_trips', 200, 'Batch calls that step nothing, timed per setting.')
FLAGS = flags.FLAGS

_PROJECTED = (1, 2, 4, 8, 16, 32)


def _nothing(unused_env):
  return None


def _block(env, actions):
  """Seconds per batched step over `actions`."""
  start = time.perf_counter()
  for action in actions:
    env.step(action)
  return (time.perf_counter() - start) / len(actions)


def _round_trip(env, count):
  """Seconds per batch call that steps no environment: the messaging alone."""
  start = time.perf_counter()
  for _ in range(count):
    env.call(_nothing)
  return (time.perf_counter() - start) / count


def _learner_costs(factory, num_envs):
  """Seconds per batch step of PPO choosing actions, and per update, on `num_envs` envs."""
  torch.set_num_threads(1)  # As run.py's loop does.
  config = experiments.TrainConfig(task=FLAGS.task, num_envs=num_envs)
  config = experiments.resolved(config, registry.method(config.agent))
  learner_config = ppo.PPOConfig()
  with vector_env.batched(factory, num_envs, 0) as env:
    network = training.network_config(config, env.observation_spec(), env.action_spec().shape[0])
    adder = adders.RolloutAdder(learner_config.rollout_length)
    learner = ppo.PPOLearner(network, adder, learner_config)
    agent = training.on_policy_agent(learner, adder, env.action_spec())(lambda metrics: None)
    acting, updates = [], []
    select, step = agent.select_action, learner.step

    def timed(times, function):
      def call(*args):
        start = time.perf_counter()
        result = function(*args)
        times.append(time.perf_counter() - start)
        return result
      return call

    agent.select_action, learner.step = timed(acting, select), timed(updates, step)
    # Three rollouts; the first update (and its first actions) warm up and are not counted.
    loop = environment_loop.EnvironmentLoop(env, agent)
    loop.run(num_steps=3 * learner_config.rollout_length * num_envs)
  return (statistics.median(acting), statistics.median(updates[1:]),
          learner_config.rollout_length, network.hidden)


def main(argv):
  del argv
  num_envs, steps = FLAGS.num_envs, FLAGS.steps
  workers, actor_counts = [int(w) for w in FLAGS.workers], [int(a) for a in FLAGS.actors]
  ray = ray_env.ray_module()
  if FLAGS.ray_address:
    ray.init(address=FLAGS.ray_address)
  else:
    ray.init(num_cpus=max(os.cpu_count() or 1, sum(actor_counts)), include_dashboard=False)
  factory = functools.partial(environments.make_environment, 'locogen_ant', FLAGS.task, {}, 0)
  print(f'{num_envs} x locogen_ant:{FLAGS.task}, {steps} batched steps per setting in '
        f'{FLAGS.rounds} interleaved rounds, random actions; {os.cpu_count()} CPUs, load average '
        f'{os.getloadavg()[0]:.2f}; Ray {ray.__version__} on '
        f'{FLAGS.ray_address or "this machine"} ({ray.cluster_resources().get("CPU", 0):g} CPUs)')

  settings = {('local', w): vector_env.batched(factory, num_envs, w) for w in workers}
  settings.update({('ray', a): ray_env.RayBatchedEnvironment(factory, num_envs, a)
                   for a in actor_counts})
  actions = np.random.default_rng(0).normal(0, 0.3, (steps, num_envs, 8))
  blocks = np.array_split(actions, FLAGS.rounds)
  times = {key: [] for key in settings}
  trips = {}
  try:
    for env in settings.values():
      env.reset()
      _block(env, actions[:20])  # Warm up: the first steps of a process are slower.
    for block in blocks:
      for key, env in settings.items():
        times[key].append(_block(env, block))
    for key, env in settings.items():
      trips[key] = _round_trip(env, FLAGS.round_trips) if key[1] else None
  finally:
    for env in settings.values():
      env.close()
  per_batch = {key: statistics.median(t) for key, t in times.items()}

  baseline = ('local', max(workers))
  print(f'\n{"setting":>18} {"steps/s":>9} {"ratio":>7} {"ms/batch":>9} {"overhead ms":>12} '
        f'{"round trip ms":>14}')
  for (kind, count), seconds in per_batch.items():
    local = per_batch.get(('local', count))
    overhead = ('-' if kind == 'local' or local is None else
                f'{(seconds - local) * 1e3:+.2f}')
    name = f'{kind} {count} {"workers" if kind == "local" else "actors"}'
    trip = trips[(kind, count)]
    trip = '-' if trip is None else f'{trip * 1e3:.2f}'  # In process: no messages.
    print(f'{name:>18} {num_envs / seconds:>9.0f} {per_batch[baseline] / seconds:>6.2f}x '
          f'{seconds * 1e3:>9.2f} {overhead:>12} {trip:>14}')

  choose, update, rollout_length, hidden = _learner_costs(factory, num_envs)
  learn = choose + update / rollout_length  # The driver's own work per batch step.
  env_step = per_batch[('local', 0)] / num_envs  # One environment step, stepped in process.
  ray_trip = statistics.median([trips[('ray', a)] for a in actor_counts])
  print(f'\nPPO on the same {num_envs} environments (defaults, {"x".join(map(str, hidden))} '
        f'network, 1 torch thread): choosing actions {choose * 1e3:.2f} ms per batch step, one '
        f'update {update * 1e3:.0f} ms per {rollout_length} batch steps, so '
        f'{learn * 1e3:.2f} ms of learner per batch step.')
  busy = num_envs * env_step / learn
  print(f'Actors that keep one learner busy: num_envs x env step / learner per batch step = '
        f'{num_envs} x {env_step * 1e6:.0f} us / {learn * 1e3:.2f} ms = {busy:.1f}, so '
        f'{max(1, int(np.ceil(busy)))}; beyond that many, actors wait for the learner.')
  print(f'Projected steps/s of run.py\'s loop, which acts and learns in turn: num_envs / '
        f'(num_envs x env step / N + Ray round trip {ray_trip * 1e3:.2f} ms + learner):')
  print('  ' + ', '.join(
      f'N={n}: {num_envs / (num_envs * env_step / n + ray_trip + learn):.0f}'
      for n in _PROJECTED) + f'; limit {num_envs / (ray_trip + learn):.0f}')
  print('Assumes: each actor has a core of its own; a round trip as measured here (a network '
        'between machines adds its latency per batch step); environment steps of random-action '
        'episodes (frequent falls and resets); PPO\'s defaults on one driver thread, for '
        f'{num_envs} environments (the update grows with num_envs, the per-step costs do not).')


if __name__ == '__main__':
  app.run(main)
