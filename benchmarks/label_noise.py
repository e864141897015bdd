r"""How much of a seeded label's improvement on the network repeats, and whether a fit learns it.

  python benchmarks/label_noise.py [--policy=goto_distilled] [--settings=0.3:64,1.0:64,0.3:256]
      [--checkpoint=runs/goto_distilled_s0/checkpoint.pt --network=.../policy_round11.pt]

Repeatability: along 2 goto episodes (150 steps each) driven by one label stream, every state is
labelled twice by `labels.SeededPlanner` with different noise seeds. With c1, c2 the two labels
minus the network's own action, the repeatable share is mean(c1 . c2) / mean(|c1|^2): 1 if the
correction is a function of the state, 0 if it is noise. One row per TEMPERATURE:SAMPLES.

Refit (with --checkpoint, a distill_seeded run's): the network of --network (the round before the
checkpoint's last) scored on the checkpoint's last round of labels, then refitted on the rounds
before it as distill_seeded fits (clipped, normaliser kept) for 10, 30 and 100 epochs and scored
again: if the score does not rise, the labels' improvement is not learnable from the state.
"""

import copy
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np
import torch

from agents import policies
from agents.learners import regression
from agents.planning import labels
from agents.utils import checkpointing
import locogen_suite

flags.DEFINE_string('policy', 'goto_distilled', 'The seed network (a goto policy file).')
flags.DEFINE_list('settings', ['0.3:64', '1.0:64', '0.3:256'], 'TEMPERATURE:SAMPLES pairs.')
flags.DEFINE_string('checkpoint', '', "A distill_seeded run's checkpoint.pt, for the refit.")
flags.DEFINE_string('network', '', 'With --checkpoint: the policy file of the round before its '
                    'last.')
FLAGS = flags.FLAGS


def repeatable_share(seed, temperature, samples, episodes=2, steps=150):
  config = labels.LabelConfig(temperature=temperature, num_samples=samples)
  first, second = [], []
  for episode in range(episodes):
    env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 100 + episode})
    one = labels.SeededPlanner(env, seed.actions, config, (1, episode))
    two = labels.SeededPlanner(env, seed.actions, config, (2, episode))
    time_step = env.reset()
    for _ in range(steps):
      own = seed.actions(time_step.observation)
      label = one(time_step)
      first.append(label - own)
      second.append(two(time_step) - own)
      time_step = env.step(label)
      if time_step.last():
        break
    one.close()
    two.close()
    env.close()
  first, second = np.array(first), np.array(second)
  energy = np.square(first).sum(1).mean()
  return len(first), energy, (first * second).sum(1).mean() / energy


def r_squared(network, inputs, targets):
  with torch.no_grad():
    predicted = np.clip(network(torch.from_numpy(inputs)).numpy(), -1, 1)
  return 1 - np.square(predicted - targets).sum(1).mean() / targets.var(0).sum()


def refit(checkpoint, network_path):
  state = checkpointing.load(checkpoint)
  inputs = [x.numpy() for x in state['inputs']]
  targets = [y.numpy() for y in state['targets']]
  train_x, train_y = np.concatenate(inputs[:-1]), np.concatenate(targets[:-1])
  network = policies.network_of(policies.load_policy(network_path))
  print(f'the network on the last round ({len(inputs[-1])} labels): '
        f'R^2 {r_squared(network, inputs[-1], targets[-1]):.3f}')
  for epochs, rate in ((10, 3e-4), (30, 1e-3), (100, 1e-3)):
    fitted = copy.deepcopy(network)
    regression.regress(fitted, train_x, train_y, epochs, 256, rate, update_normalizer=False,
                       clipped=True)
    print(f'refitted on the {len(train_x)} labels before, {epochs} epochs at {rate:g}: '
          f'R^2 {r_squared(fitted, inputs[-1], targets[-1]):.3f}', flush=True)


def main(argv):
  del argv
  torch.set_num_threads(1)  # The planner's rollout threads get the cores.
  seed = policies.load_policy(policies.resolve(FLAGS.policy))
  print(f'{"temperature":>11s} {"samples":>7s} {"states":>6s} {"|correction|^2":>14s} '
        f'{"repeatable share":>16s}')
  for setting in FLAGS.settings:
    temperature, samples = setting.split(':')
    count, energy, share = repeatable_share(seed, float(temperature), int(samples))
    print(f'{float(temperature):11g} {int(samples):7d} {count:6d} {energy:14.3f} {share:16.2f}',
          flush=True)
  if FLAGS.checkpoint:
    refit(FLAGS.checkpoint, FLAGS.network)


if __name__ == '__main__':
  app.run(main)
