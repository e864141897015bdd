r"""How well a network can predict the planner's actions from the state: the crux of distilling it.

  python benchmarks/label_predictability.py [--episodes=4] [--steps=400] [--only=seeded]

For each planner setting, the planner (64 samples, replanning every step, as `distill` and
`block_alternate_to` label) walks along +x for --episodes episodes, labelling every state it
visits. A 128x128 tanh network is fitted to the first 80 % of the labels (30 epochs, the
methods' regression) and scored on the last 20 %: R^2 = 1 - MSE / variance of the held-out
labels, both summed over the 8 controls. It also prints the smoothness of the labels (the mean
squared change from one step to the next) and the planner's speed. R^2 near 0 means the labels
are mostly what the state does not show: the winning noise, and the plan's phase.

The 'seeded' settings label as `distill_seeded` does (agents/planning/labels.py): every label
planned afresh around a network's own plan, here the pretrained takeover walker's along +x
(`walk_pos_x.pt`), or a network that stands still (zero actions). For them it also prints the
R^2 of the seed network fine-tuned on the same labels as distill_seeded fits it ("from seed"),
of the seed's own actions, unfitted ("seed alone"), and, as a control, the R^2 of the same fresh
128x128 fit to the seed's own actions instead of the labels ("control"): those are a function
of the state by construction, so where the fresh fit scores no better on them, what limits it
is the number of labels, not their noise.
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
from agents import policies
from agents.envs import observations
from agents.learners import regression
from agents.planning import labels as labels_lib
from agents.planning import planner as planner_lib
import locogen_suite

flags.DEFINE_integer('episodes', 4, 'Labelled episodes per setting.', lower_bound=1)
flags.DEFINE_integer('steps', 400, 'Control steps per episode at most.', lower_bound=10)
flags.DEFINE_string('only', '', 'Run only the settings whose name contains this.')
FLAGS = flags.FLAGS

SETTINGS = {
    'sampling, noise 0.6 (default)': {},
    'mppi, temperature 0.1, noise 0.4': dict(method='mppi', temperature=0.1, noise=0.4),
    'mppi, temperature 0.3, noise 0.3': dict(method='mppi', temperature=0.3, noise=0.3),
    'seeded by the walker (distill_seeded)': dict(seed='walk_pos_x.pt'),
    'seeded by a standing network': dict(seed=None),
}
_STANDING = np.zeros(8)


def _seed_policy(options):
  if 'seed' not in options:
    return None
  name = options['seed']
  return (policies.load_policy(policies.resolve(name)) if name else
          type('Standing', (), {'actions': staticmethod(lambda observation: _STANDING)})())


def label(options, episodes, steps):
  """(inputs, labels, keys, mean speed, and for a seed network its own actions and inputs)."""
  inputs, labels, speeds, own, seen = [], [], [], [], []
  seed = _seed_policy(options)
  network = policies.network_of(seed) if seed is not None else None
  for episode in range(episodes):
    env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': episode})
    keys = [k for k in env.observation_spec() if k != 'command']
    if seed is None:
      policy = planner_lib.mpc_policy(env, num_samples=64, replan_every=1, seed=episode,
                                      **options)
    else:
      policy = labels_lib.SeededPlanner(env, seed.actions, labels_lib.LabelConfig(), episode)
    timestep = env.reset()
    for _ in range(steps):
      action = policy(timestep)
      inputs.append(observations.flatten(timestep.observation, keys))
      labels.append(action.astype(np.float32))
      if seed is not None:
        own.append(seed.actions(timestep.observation))
      if network is not None:  # What the seed network reads: the command of its FixedHeading.
        seen.append(observations.flatten(seed.observation(timestep.observation),
                                         network.config.obs_keys))
      timestep = env.step(action)
      speeds.append(env.physics.horizontal_velocity()[0])
      if timestep.last():
        break
    policy.close()
    env.close()
  return (np.array(inputs), np.array(labels), keys, float(np.mean(speeds)), np.array(own),
          np.array(seen, np.float32), network)


def r_squared(predicted, labels):
  return 1 - np.square(predicted - labels).sum(1).mean() / labels.var(0).sum()


def main(argv):
  del argv
  torch.set_num_threads(1)  # The planner's threads get the cores.
  print(f'{"planner":40s} {"labels":>6s} {"R^2":>5s} {"held-out MSE":>12s} {"variance":>8s} '
        f'{"step change":>11s} {"speed":>6s} {"from seed":>9s} {"seed alone":>10s} '
        f'{"control":>7s}')
  for name, options in SETTINGS.items():
    if FLAGS.only not in name:
      continue
    start = time.time()
    inputs, labels, keys, speed, own, seen, seed = label(options, FLAGS.episodes, FLAGS.steps)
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
    from_seed = alone = control = ''
    if len(own):
      alone = f'{r_squared(own[split:], labels[split:]):.2f}'
    if seed is not None:
      # The control: the same fresh fit to the seed's own actions, which are a function of the
      # state by construction. Where it scores no better, the fit is short of data, not labels.
      own = own.astype(np.float32)
      fresh = networks.GaussianPolicy(network.config)
      regression.regress(fresh, inputs[:split], own[:split], 30, 256, 1e-3)
      with torch.no_grad():
        control = f'{r_squared(fresh(torch.from_numpy(inputs[split:])).numpy(), own[split:]):.2f}'
      regression.regress(seed, seen[:split], labels[:split], 10, 256, 3e-4,
                         update_normalizer=False, clipped=True)
      with torch.no_grad():
        fitted = np.clip(seed(torch.from_numpy(seen[split:])).numpy(), -1, 1)
      from_seed = f'{r_squared(fitted, labels[split:]):.2f}'
    print(f'{name:40s} {len(labels):6d} {r_squared(predicted, labels[split:]):5.2f} '
          f'{mse:12.2f} {variance:8.2f} {change:11.2f} {speed:6.2f} {from_seed:>9s} '
          f'{alone:>10s} {control:>7s}   ({time.time() - start:.0f} s)', flush=True)


if __name__ == '__main__':
  app.run(main)
