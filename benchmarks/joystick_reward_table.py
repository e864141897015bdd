r"""What the joystick's reward pays a standing ant, a tracking one and a walker, per command speed.

  python benchmarks/joystick_reward_table.py [--walker_speed=2.37]

For each commanded speed along +x, the per-step reward (in [0, 1]) of an upright ant that
stands still, one that moves at exactly the commanded velocity, and one that walks at
--walker_speed along the command whatever its size (walk_takeover's full-speed gait, which it
keeps on any non-zero unit heading). Beside them, what legged_gym's and Playground's tracking
kernel exp(-|v_cmd - v|^2 / 0.25) would pay the standing ant: the trap of Playground's issue
#361, where standing earns most of a slow command's reward. Prints a markdown table.
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import mujoco
import numpy as np

import locogen_suite

flags.DEFINE_float('walker_speed', 2.37, 'm/s of the walker along the command (walk_takeover '
                   'on compare\'s headings row).')
FLAGS = flags.FLAGS
SPEEDS = (0.0, 0.2, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)
_SIGMA = 0.25  # legged_gym's tracking_sigma.


def reward_at(env, command, velocity):
  """The joystick's reward for an upright ant moving at world `velocity` under `command`."""
  physics = env.physics
  env.task.set_command(command)
  physics.data.qpos[2] = 0.75
  physics.data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
  physics.data.qvel[:] = 0.0
  physics.data.qvel[:2] = velocity
  mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
  return float(env.task.get_reward(physics))


def rows(walker_speed):
  env = locogen_suite.load('locogen_ant', 'joystick', task_kwargs={'random': 0})
  env.reset()
  table = []
  for speed in SPEEDS:
    command = (speed, 0.0)
    walker = (walker_speed, 0.0) if speed else (0.0, 0.0)
    table.append({'speed': speed, 'standing': reward_at(env, command, (0.0, 0.0)),
                  'tracking': reward_at(env, command, command),
                  'walker': reward_at(env, command, walker),
                  'gaussian_standing': math.exp(-speed ** 2 / _SIGMA)})
  env.close()
  return table


def main(argv):
  del argv
  print(f'| command (m/s) | standing still | tracking exactly | walking at {FLAGS.walker_speed:g} '
        'm/s | exp(-err^2/0.25), standing |')
  print('|---|---|---|---|---|')
  for row in rows(FLAGS.walker_speed):
    print(f'| {row["speed"]:.1f} | {row["standing"]:.2f} | {row["tracking"]:.2f} | '
          f'{row["walker"]:.2f} | {row["gaussian_standing"]:.2f} |')


if __name__ == '__main__':
  app.run(main)
