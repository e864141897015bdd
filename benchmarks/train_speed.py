r"""End-to-end training throughput and learning: our PPO against Stable-Baselines3's PPO.

  python benchmarks/train_speed.py [--task=walk_pos_x] [--num_steps=1000000] [--sb3_envs=1]

Both learn the same locogen task for the same number of environment steps, in the same run:
ours with `agents/run.py`'s defaults, SB3's PPO with its default MlpPolicy and hyperparameters on
the task through the Gymnasium bridge (Shimmy, then FlattenObservation). It prints each one's
steps/s including learning, their ratio, and the mean speed along the command (m/s) of the
episodes in the last tenth of each run; it writes both learning curves to
benchmarks/results/train_speed.png and the figures to benchmarks/results/train_speed.json.
"""

import csv
import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault('MUJOCO_GL', 'egl')

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np

from agents.utils import files

flags.DEFINE_string('task', 'walk_pos_x', 'locogen_ant task.')
flags.DEFINE_integer('num_steps', 1_000_000, 'Environment steps for each learner.')
flags.DEFINE_integer('sb3_envs', 1, 'Environments for SB3 (its default is 1).')
flags.DEFINE_integer('seed', 0, 'Seed.')
flags.DEFINE_string('out', os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results'),
                    'Where to write the plot and JSON.')
FLAGS = flags.FLAGS


def _train_ours(workdir):
  from agents import experiments  # pylint: disable=g-import-not-at-top
  # No final evaluation: the timed part is training, as for Stable-Baselines3.
  config = experiments.TrainConfig(task=FLAGS.task, num_steps=FLAGS.num_steps, seed=FLAGS.seed,
                                  workdir=workdir, eval_episodes=0)
  start = time.time()
  experiments.train(config, progress=False)
  seconds = time.time() - start
  with open(os.path.join(workdir, 'episodes.csv')) as f:
    curve = [(int(r['steps']), float(r['speed'])) for r in csv.DictReader(f)]
  return seconds, curve


def _train_sb3():
  import gymnasium as gym  # pylint: disable=g-import-not-at-top
  from gymnasium import wrappers
  import stable_baselines3 as sb3
  from stable_baselines3.common import vec_env
  import torch

  import locogen_suite.gym_envs  # pylint: disable=unused-import,g-import-not-at-top

  curve = []

  class SpeedLog(gym.Wrapper):
    """Records each episode's mean speed along the command, read from the dm_control task."""

    def reset(self, **kwargs):
      self._speeds = []
      return self.env.reset(**kwargs)

    def step(self, action):
      result = self.env.step(action)
      dm_env = self.env.unwrapped._env  # pylint: disable=protected-access
      self._speeds.append(dm_env.task.command_velocity(dm_env.physics)[0])
      if result[2] or result[3]:
        curve.append((model.num_timesteps, float(np.mean(self._speeds))))
      return result

  torch.set_num_threads(1)
  env_id = locogen_suite.gym_envs.env_id('locogen_ant', FLAGS.task)
  env = vec_env.DummyVecEnv([
      lambda: SpeedLog(wrappers.FlattenObservation(gym.make(env_id)))
      for _ in range(FLAGS.sb3_envs)])
  model = sb3.PPO('MlpPolicy', env, seed=FLAGS.seed, device='cpu', verbose=0)
  start = time.time()
  model.learn(total_timesteps=FLAGS.num_steps)
  return time.time() - start, curve


def _final_speed(curve):
  """Mean speed of the episodes that ended in the last tenth of the run."""
  last = [speed for steps, speed in curve if steps >= 0.9 * FLAGS.num_steps]
  return float(np.mean(last)) if last else float('nan')


def _plot(curves, path):
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use('Agg')
  from matplotlib import pyplot as plt
  figure, axis = plt.subplots(figsize=(7, 4))
  for label, curve in curves.items():
    steps, speeds = np.array(curve).T
    window = max(1, len(speeds) // 50)
    smooth = np.convolve(speeds, np.ones(window) / window, mode='valid')
    axis.plot(steps[window - 1:], smooth, label=label)
  axis.set_xlabel('environment steps')
  axis.set_ylabel('episode mean speed along the command (m/s)')
  axis.set_title(f'locogen_ant:{FLAGS.task}')
  axis.grid(alpha=0.3)
  axis.legend()
  figure.tight_layout()
  with files.atomic_path(path) as temporary:
    figure.savefig(temporary, dpi=120)


def main(argv):
  del argv
  os.makedirs(FLAGS.out, exist_ok=True)
  print(f'locogen_ant:{FLAGS.task}, {FLAGS.num_steps} steps each, load average '
        f'{os.getloadavg()[0]:.2f}')
  with tempfile.TemporaryDirectory() as workdir:
    ours_seconds, ours_curve = _train_ours(os.path.join(workdir, 'ours'))
  print(f'ours: {FLAGS.num_steps / ours_seconds:,.0f} steps/s, final speed '
        f'{_final_speed(ours_curve):.2f} m/s')
  sb3_seconds, sb3_curve = _train_sb3()
  print(f'sb3:  {FLAGS.num_steps / sb3_seconds:,.0f} steps/s, final speed '
        f'{_final_speed(sb3_curve):.2f} m/s')
  results = {
      'task': FLAGS.task, 'num_steps': FLAGS.num_steps, 'sb3_envs': FLAGS.sb3_envs,
      'ours_steps_per_second': FLAGS.num_steps / ours_seconds,
      'sb3_steps_per_second': FLAGS.num_steps / sb3_seconds,
      'throughput_ratio': sb3_seconds / ours_seconds,
      'ours_final_speed': _final_speed(ours_curve), 'sb3_final_speed': _final_speed(sb3_curve)}
  print(f'throughput ratio (ours / sb3): {results["throughput_ratio"]:.2f}x')
  _plot({'locogen PPO': ours_curve, 'SB3 PPO (MlpPolicy)': sb3_curve},
        os.path.join(FLAGS.out, 'train_speed.png'))
  files.write_text(os.path.join(FLAGS.out, 'train_speed.json'),
                          json.dumps(results, indent=2) + '\n')


if __name__ == '__main__':
  app.run(main)
