r"""Off-policy training throughput and learning: our SAC against Stable-Baselines3's SAC.

  python benchmarks/off_policy_speed.py [--task=walk_pos_x] [--num_steps=20000] [--utd=1]
      [--num_envs=32] [--threads=1] [--sb3_threads=1] [--chunk=2000] [--sb3=true]

Both learn the same locogen task for the same number of environment steps, with the same
update-to-data ratio and the same warm-up of uniformly random actions, in the same run. Ours:
`agents/learners/sac.py` with its defaults, acting in `--num_envs` environments on two worker
processes through `EnvironmentLoop`. SB3: SAC with its default MlpPolicy (256x256) and
hyperparameters (batch 256, one environment) on the task through the Gymnasium bridge (Shimmy,
then FlattenObservation), with `learning_starts` set to our warm-up and `gradient_steps` to the UTD.

The two alternate in chunks of `--chunk` steps, each timed on its own, so that a change in the
machine's load during the run falls on both. The script prints steps/s including learning for each,
their ratio, and the mean speed along the command (m/s) of the episodes that ended in the last
quarter of each run; it writes the figures and both learning curves to
benchmarks/results/off_policy_speed.json.
"""

import functools
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault('MUJOCO_GL', 'egl')

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np
import torch

from agents import agent as agent_lib
from agents import environment_loop
from agents import networks
from agents.adders import replay
from agents.envs import environments
from agents.envs import vector_env
from agents.learners import sac
from agents.utils import counting
from agents.utils import files

flags.DEFINE_string('task', 'walk_pos_x', 'locogen_ant task.')
flags.DEFINE_integer('num_steps', 20_000, 'Environment steps for each learner.')
flags.DEFINE_float('utd', 1.0, 'Gradient updates per environment step, for both.')
flags.DEFINE_integer('warmup', 5000, 'Steps of uniformly random actions before learning, for both.')
flags.DEFINE_integer('num_envs', 32, 'Our environments, stepped together.')
flags.DEFINE_integer('num_workers', 2, 'Our environment worker processes.')
flags.DEFINE_integer('threads', 1, 'torch threads while ours runs.')
flags.DEFINE_integer('sb3_threads', 1, "torch threads while SB3 runs (torch's default is 2 here).")
flags.DEFINE_string('matmul_precision', None, "Our learner's matmul precision; None: its default.")
flags.DEFINE_integer('actor_every', None, "Our learner's critic updates per actor update.")
flags.DEFINE_integer('chunk', 2000, 'Steps each runs before the other takes over.')
flags.DEFINE_bool('sb3', True, 'Also run SB3 (False: ours alone, for a learning check).')
flags.DEFINE_integer('seed', 0, 'Seed.')
flags.DEFINE_string('out', os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results'),
                    'Where to write the JSON.')
FLAGS = flags.FLAGS


class _Ours:
  """Our SAC in a BatchedEnvironment, advanced `chunk` steps at a time."""

  def __init__(self):
    make = functools.partial(environments.make_environment, 'locogen_ant', FLAGS.task, {},
                             FLAGS.seed)
    self.environment = vector_env.batched(
        make, FLAGS.num_envs, FLAGS.num_workers, info=environments.command_velocity)
    spec = self.environment.observation_spec()
    # A walk task's primitive leaves out the command, so that it runs unchanged in other tasks.
    keys = tuple(k for k in spec if k != 'command')
    action_size = self.environment.action_spec().shape[0]
    overrides = {'utd': FLAGS.utd, 'warmup_steps': FLAGS.warmup}
    if FLAGS.matmul_precision:
      overrides['matmul_precision'] = FLAGS.matmul_precision
    if FLAGS.actor_every:
      overrides['actor_every'] = FLAGS.actor_every
    self.config = sac.SACConfig(**overrides)
    network = sac.network_config(keys, networks.observation_size(spec, keys), action_size,
                                 self.config)
    self.table = replay.ReplayTable(self.config.replay_capacity, network.obs_dim, action_size)
    adder = replay.ReplayAdder(self.table, keys, self.config.n_step, self.config.discount)
    self.learner = sac.SACLearner(network, self.table, self.config, seed=FLAGS.seed)
    self.metrics = {}
    actor = sac.SACActor(sac.SquashedGaussianPolicy(network, self.config.log_std_bounds),
                         self.learner, adder, self.config.warmup_steps, seed=FLAGS.seed)
    agent = agent_lib.Agent(actor, self.learner, on_update=self.metrics.update)
    self.counter = counting.Counter()
    self.loop = environment_loop.EnvironmentLoop(self.environment, agent, self.counter)
    self.steps, self.seconds, self.curve = 0, 0.0, []

  def run(self, steps):
    torch.set_num_threads(FLAGS.threads)
    start = time.time()
    results = self.loop.run(num_steps=steps)
    self.seconds += time.time() - start
    # The loop stops at the first batch step past `steps`, so count what it did.
    self.steps = self.counter.get_counts()['steps']
    for result in results:  # Episodes that ended within the chunk, stamped with its end.
      self.curve.append((self.steps, result['speed']))

  def close(self):
    self.environment.close()


class _SB3:
  """Stable-Baselines3's SAC with its defaults, advanced `chunk` steps at a time."""

  def __init__(self):
    import gymnasium as gym  # pylint: disable=g-import-not-at-top
    from gymnasium import wrappers
    import stable_baselines3 as sb3
    import locogen_suite.gym_envs  # pylint: disable=unused-import,g-import-not-at-top

    self.curve = []
    curve = self.curve

    class SpeedLog(gym.Wrapper):
      """Records each episode's mean speed along the command, read from the dm_control task."""

      def reset(self, **kwargs):
        self._speeds = []
        return self.env.reset(**kwargs)

      def step(self, action):
        result = self.env.step(action)
        env = self.env.unwrapped._env  # pylint: disable=protected-access
        self._speeds.append(env.task.command_velocity(env.physics)[0])
        if result[2] or result[3]:
          curve.append((model.num_timesteps, float(np.mean(self._speeds))))
        return result

    env_id = locogen_suite.gym_envs.env_id('locogen_ant', FLAGS.task)
    env = SpeedLog(wrappers.FlattenObservation(gym.make(env_id)))
    # gradient_steps=utd with train_freq=1 is SB3's update-to-data ratio (for integer utd).
    model = sb3.SAC('MlpPolicy', env, seed=FLAGS.seed, device='cpu', verbose=0,
                    learning_starts=FLAGS.warmup, gradient_steps=max(1, round(FLAGS.utd)))
    self.model, self.seconds, self.steps = model, 0.0, 0

  def run(self, steps):
    torch.set_num_threads(FLAGS.sb3_threads)
    start = time.time()
    self.model.learn(total_timesteps=steps, reset_num_timesteps=self.steps == 0)
    self.seconds += time.time() - start
    self.steps = self.model.num_timesteps

  def close(self):
    self.model.env.close()


def _final_speed(curve, num_steps):
  """Mean speed of the episodes that ended in the last quarter of the run."""
  last = [speed for steps, speed in curve if steps >= 0.75 * num_steps]
  return float(np.mean(last)) if last else float('nan')


def main(argv):
  del argv
  if FLAGS.utd != round(FLAGS.utd) and FLAGS.sb3:
    raise app.UsageError('SB3 takes an integer update-to-data ratio; give an integer --utd.')
  print(f'locogen_ant:{FLAGS.task}, {FLAGS.num_steps} steps each, utd {FLAGS.utd}, warm-up '
        f'{FLAGS.warmup}, load average {os.getloadavg()[0]:.2f}')
  runners = {'ours': _Ours()}
  if FLAGS.sb3:
    runners['sb3'] = _SB3()
  try:
    while any(r.steps < FLAGS.num_steps for r in runners.values()):
      for name, runner in runners.items():
        if runner.steps < FLAGS.num_steps:
          runner.run(min(FLAGS.chunk, FLAGS.num_steps - runner.steps))
          recent = [s for _, s in runner.curve[-FLAGS.num_envs:]]
          print(f'{name}: {runner.steps} steps, {runner.steps / runner.seconds:,.0f} steps/s, '
                f'recent speed {np.mean(recent) if recent else float("nan"):.2f} m/s', flush=True)
  finally:
    for runner in runners.values():
      runner.close()

  ours = runners['ours']
  results = {
      'task': FLAGS.task, 'num_steps': FLAGS.num_steps, 'utd': FLAGS.utd, 'warmup': FLAGS.warmup,
      'num_envs': FLAGS.num_envs, 'threads': FLAGS.threads, 'sb3_threads': FLAGS.sb3_threads,
      'load_average': os.getloadavg()[0], 'ours_config': ours.config.to_dict(),
      'ours_steps_per_second': ours.steps / ours.seconds,
      'ours_final_speed': _final_speed(ours.curve, ours.steps), 'ours_curve': ours.curve,
      'ours_last_metrics': ours.metrics}
  print(f'ours: {results["ours_steps_per_second"]:,.0f} steps/s, final speed '
        f'{results["ours_final_speed"]:.2f} m/s')
  if FLAGS.sb3:
    sb3 = runners['sb3']
    results.update(sb3_steps_per_second=sb3.steps / sb3.seconds,
                   sb3_final_speed=_final_speed(sb3.curve, sb3.steps), sb3_curve=sb3.curve)
    results['throughput_ratio'] = results['ours_steps_per_second'] / results['sb3_steps_per_second']
    print(f'sb3:  {results["sb3_steps_per_second"]:,.0f} steps/s, final speed '
          f'{results["sb3_final_speed"]:.2f} m/s')
    print(f'throughput ratio (ours / sb3): {results["throughput_ratio"]:.2f}x')
  name = 'off_policy_speed.json' if FLAGS.sb3 else 'off_policy_speed_ours.json'
  files.write_text(os.path.join(FLAGS.out, name), json.dumps(results, indent=2) + '\n')


if __name__ == '__main__':
  app.run(main)
