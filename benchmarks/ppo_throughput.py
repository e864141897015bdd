r"""PPO's training throughput, learning included, in this checkout and in others, side by side.

  python benchmarks/ppo_throughput.py --checkouts=.,../before [--task=walk_pos_x]
      [--num_steps=300000] [--rounds=2] [--flags=--num_envs=64]

Each round trains `agents/run.py` of each checkout in turn (a `git worktree` of an older commit,
say), with the defaults, no final evaluation and a fresh temporary workdir, so that all of them
meet the same machine load. A run's steps/s is read from its learner.csv, from the first update
to the last: start-up, the first rollout and the final save are left out. It prints every run's
figure, each checkout's median, and its ratio to the first checkout's.
"""

import csv
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np

flags.DEFINE_list('checkouts', ['.'], 'Repository roots whose agents/run.py to time.')
flags.DEFINE_string('task', 'walk_pos_x', 'locogen_ant task.')
flags.DEFINE_integer('num_steps', 300_000, 'Control steps per run.')
flags.DEFINE_integer('rounds', 2, 'Runs per checkout, interleaved.')
flags.DEFINE_list('flags', [], 'More flags for every run.py.')
FLAGS = flags.FLAGS


def steps_per_second(checkout, workdir):
  """Trains once in `checkout`; returns steps/s between its first and last learner update."""
  command = [sys.executable, os.path.join(checkout, 'agents', 'run.py'), f'--task={FLAGS.task}',
             f'--num_steps={FLAGS.num_steps}', f'--workdir={workdir}', '--eval_episodes=0',
             '--checkpoint_interval=1e9'] + FLAGS.flags
  subprocess.run(command, check=True, cwd=checkout, stdout=subprocess.DEVNULL,
                 stderr=subprocess.DEVNULL, env=dict(os.environ, MUJOCO_GL='egl'))
  with open(os.path.join(workdir, 'learner.csv')) as f:
    rows = list(csv.DictReader(f))
  first, last = rows[0], rows[-1]
  return ((float(last['steps']) - float(first['steps'])) /
          (float(last['wall_seconds']) - float(first['wall_seconds'])))


def main(argv):
  del argv
  checkouts = [os.path.abspath(c) for c in FLAGS.checkouts]
  # Printed as given, so a saved printout names no folder of this machine.
  names = dict(zip(checkouts, FLAGS.checkouts))
  print(f'PPO on locogen_ant:{FLAGS.task}, {FLAGS.num_steps:,} steps a run, '
        f'{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}')
  rates = {c: [] for c in checkouts}
  with tempfile.TemporaryDirectory() as scratch:
    for round_number in range(FLAGS.rounds):
      for number, checkout in enumerate(checkouts):
        workdir = os.path.join(scratch, f'{round_number}_{number}')
        rates[checkout].append(steps_per_second(checkout, workdir))
        print(f'  round {round_number}: {names[checkout]}: {rates[checkout][-1]:,.0f} steps/s',
              flush=True)
  baseline = float(np.median(rates[checkouts[0]]))
  for checkout in checkouts:
    median = float(np.median(rates[checkout]))
    print(f'{names[checkout]}: median {median:,.0f} steps/s, {median / baseline:.2f}x the first')
  print(f'load average at the end {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
  app.run(main)
