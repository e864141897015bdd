r"""How well a network can predict the planner's actions from the state: the crux of distilling it.

  python benchmarks/label_predictability.py [--episodes=4] [--steps=400]

For each planner setting, the planner (64 samples, replanning every step, as `distill` and
`block_alternate_to` label) walks along +x for --episodes episodes, labelling every state it
visits. A 128x128 tanh network is fitted to the first 80 % of the labels (30 epochs, the
methods' regression) and scored on the last 20 %: R^2 = 1 - MSE / variance of the held-out
labels, both summed over the 8 controls. It also prints the smoothness of the labels (the mean
squared change from one step to the next) and the planner's speed. R^2 near 0 means the labels
are mostly what the state does not show: the winning noise, and the plan's phase.
"""

import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags
import numpy as np
import torch

from agents import networks
from agents.envs import observations
from agents.learners import regression
from agents.planning import planner as planner_lib
import locogen_suite

flags.DEFINE_integer('episodes', 4, 'Labelled episodes per setting.', lower_bound=1)
flags.DEFINE_integer('steps', 400, 'Control steps per episode at most.', lower_bound=10)
FLAGS = flags.FLAGS

SETTINGS = {
    'sampling, noise 0.6 (default)': {},
    'mppi, temperature 0.1, noise 0.4': dict(method='mppi', temperature=0.1, noise=0.4),
    'mppi, temperature 0.3, noise 0.3': dict(method='mppi', temperature=0.3, noise=0.3),
}


def label(options, episodes, steps):
  """(inputs, labels, speeds) of the planner walking along +x."""
  inputs, labels, speeds = [], [], []
  for episode in range(episodes):
    env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': episode})
    keys = [k for k in env.observation_spec() if k != 'command']
    policy = planner_lib.mpc_policy(env, num_samples=64, replan_every=1, seed=episode, **options)
    timestep = env.reset()
    for _ in range(steps):
      action = policy(timestep)
      inputs.append(observations.flatten(timestep.observation, keys))
      labels.append(action.astype(np.float32))
      timestep = env.step(action)
      speeds.append(env.physics.horizontal_velocity()[0])
      if timestep.last():
        break
    policy.close()
    env.close()
  return np.array(inputs), np.array(labels), keys, float(np.mean(speeds))


def main(argv):
  del argv
  torch.set_num_threads(1)  # The planner's threads get the cores.
  print(f'{"planner":34s} {"labels":>6s} {"R^2":>5s} {"held-out MSE":>12s} {"variance":>8s} '
        f'{"step change":>11s} {"speed":>6s}')
  for name, options in SETTINGS.items():
    start = time.time()
    inputs, labels, keys, speed = label(options, FLAGS.episodes, FLAGS.steps)
    split = int(0.8 * len(inputs))
    network = networks.GaussianPolicy(networks.NetworkConfig(
        obs_keys=tuple(keys), obs_dim=inputs.shape[1], action_dim=labels.shape[1],
        hidden=(128, 128), activation='tanh'))
    regression.regress(network, inputs[:split], labels[:split], 30, 256, 1e-3)
    with torch.no_grad():
      predicted = network(torch.from_numpy(inputs[split:])).numpy()
    mse = np.square(predicted - labels[split:]).sum(1).mean()
    variance = labels[split:].var(0).sum()
    change = np.square(np.diff(labels, axis=0)).sum(1).mean()
    print(f'{name:34s} {len(labels):6d} {1 - mse / variance:5.2f} {mse:12.2f} {variance:8.2f} '
          f'{change:11.2f} {speed:6.2f}   ({time.time() - start:.0f} s)', flush=True)


if __name__ == '__main__':
  app.run(main)
