"""`distill_seeded`: the planner distilled into a network through plans seeded by the network.

Approach 1 of the study with labels a network can fit (agents/planning/labels.py): every label is
the planner's improvement of the network's own plan from that state, so it is a function of the
state and the network, not of a plan in progress.

  start:     the network of --init_policy (default: the pretrained `walk_takeover`, which walks
             along any heading), run on goto through `GoalVelocity`: its command is the unit
             vector to the goal, shrinking to zero over the last `slow_distance` metres.
  round k:   the planner, seeded by the network, acts and labels `episodes_per_round` goto
             episodes with goal jumps (local, or on Ray actors with --actors=ray);
             the network is regressed onto the labels of the last `window` rounds, from its
             current weights and with its observation normaliser kept, so that it moves from
             the walker it was towards the planner's improvement of it;
             the network alone then runs compare's moving-goal protocol for `eval_episodes`.
The labels improve on the network; the better the network, the better the next labels (policy
iteration with the planner as the improvement step, as in BMPC).

Each round's network is also kept as policy_roundK.pt. distill_seeded.csv holds, per round: labels, planner seconds and wall time, the fit (MSE, and the
share of label variance left), the labelled episodes' falls, and the network's success and falls
on moving goals. A checkpoint (network, window of labels, round) is written after every round,
so a kill loses at most one round's labelling, and --resume goes on.
"""

import dataclasses
import os

import numpy as np
import torch

from agents import networks
from agents import policies
from agents.comparison import measure
from agents.experiments import overrides
from agents.experiments import phased
from agents.learners import regression
from agents.planning import labels as labels_lib
from agents.utils import repository

NAME = 'distill_seeded'
HELP = 'the planner distilled through plans seeded by the network (BMPC-style labels)'
TASKS = ('goto',)
PRESET = {}
CONTROLLERS = {'distill_seeded': 'goto_distilled.pt'}
FINE_TUNES = True
RAY = True  # Label collection (agents/planning/labels.py).
LOG = 'distill_seeded'
START = 'walk_takeover.pt'  # In --primitives, without --init_policy.


@dataclasses.dataclass
class DistillSeededConfig(labels_lib.LabelConfig):
  rounds: int = 12  # 0 writes the start network as the goto controller, unchanged: the baseline.
  episodes_per_round: int = 20  # Labelled episodes per round (episode_steps labels each).
  window: int = 4  # Rounds of labels the network is fitted to (older ones come from older plans).
  slow_distance: float = 1.0  # GoalVelocity's: the command shrinks to zero over this distance.
  regression_epochs: int = 10
  regression_batch_size: int = 256
  regression_learning_rate: float = 3e-4
  eval_episodes: int = 10  # Moving-goal episodes per round (compare's protocol, held-out seed).

  def validate(self):
    super().validate()
    if min(self.episodes_per_round, self.window, self.regression_epochs) < 1 or self.rounds < 0:
      raise ValueError('episodes_per_round, window and regression_epochs must be positive, and '
                       'rounds non-negative.')
    if self.slow_distance <= 0 or self.eval_episodes < 0:
      raise ValueError('slow_distance must be positive and eval_episodes non-negative.')


def _start_network(path):
  """The GaussianPolicy of the policy file at `path` (through its wrappers)."""
  network = policies.network_of(policies.load_policy(path))
  if not isinstance(network, networks.GaussianPolicy) or 'command' not in network.config.obs_keys:
    raise ValueError(f'--init_policy {path} must hold one network that reads a heading command, '
                     'such as agents/pretrained/walk_takeover.pt.')
  return network


def collectors(config, network_config, settings):
  """Local collection (one process, the planner on both cores) or Ray actors (--actors=ray)."""
  args = (network_config, labels_lib.LabelConfig(**{
      field.name: getattr(settings, field.name)
      for field in dataclasses.fields(labels_lib.LabelConfig)}), config.seed,
          settings.slow_distance)
  if config.actors == 'ray':
    return labels_lib.RayCollectors(*args, num_actors=config.num_actors,
                                    address=config.ray_address, domain=config.domain)
  return labels_lib.LocalCollectors(*args, domain=config.domain, nthread=config.num_workers)


class Learner(phased.Learner):
  """The network and the window of labels; phase 0 runs the start network alone (the curve's
  origin), and each later phase is one round: label, regress, run the network alone."""
  LOG = LOG

  def __init__(self, config, run, resources):
    super().__init__(config, run)
    self.settings = settings = overrides.settings(config, DistillSeededConfig())
    settings.validate()
    start_path = config.init_policy or os.path.join(config.primitives, START)
    self.network = _start_network(start_path)
    self.description = {'task': config.task, 'domain': config.domain, 'agent': NAME,
                        'network': self.network.config.to_dict(),
                        'start': policies.sha256(start_path),
                        'settings': dict(dataclasses.asdict(settings), rounds=None)}
    self.metadata['init_policy'] = repository.recorded_path(start_path)
    self.num_phases = settings.rounds + 1
    self.window, self.round, self.labels, self.planner_seconds = [], 0, 0, 0.0
    self.pool = collectors(config, self.network.config, settings)
    resources.callback(self.pool.close)

  def restore(self, state):
    self.network.load_state_dict(state['policy'])
    self.window = [(x.numpy(), y.numpy()) for x, y in zip(state['inputs'], state['targets'])]
    self.round, self.labels = int(state['round']), int(state['labels'])
    self.planner_seconds = float(state['planner_seconds'])
    return self.round + 1  # The start network's row came first.

  def save(self):
    return {'policy': self.network.state_dict(), 'round': self.round, 'updates': self.round,
            'labels': self.labels, 'counter': {'steps': self.labels},
            'planner_seconds': self.planner_seconds,
            'inputs': [torch.from_numpy(x) for x, _ in self.window],
            'targets': [torch.from_numpy(y) for _, y in self.window]}

  def progress(self):
    return self.round, self.settings.rounds

  def step(self, index, bar, checkpoint):
    del bar, checkpoint  # A round resumes from its start; the procedure moves the bar.
    settings, config = self.settings, self.config
    if index == 0:  # The start network's row: the curve's origin.
      if not settings.eval_episodes:
        return None
      self.save_policy(self.run.policy_path)
      return dict(round=0, labels=0, planner_seconds=0.0, wall_seconds=self.wall_seconds(),
                  **self._moving(self.run.policy_path), steps=0)
    first = self.round * settings.episodes_per_round
    batch = self.pool.collect(self.network.state_dict(),
                              range(first, first + settings.episodes_per_round))
    self.planner_seconds += batch['planner_seconds']
    self.labels += batch['steps']
    self.window = (self.window + [(batch['inputs'], batch['labels'])])[-settings.window:]
    inputs = np.concatenate([x for x, _ in self.window])
    targets = np.concatenate([y for _, y in self.window])
    # The share of the new labels' variance that the network's own actions already explain.
    before = 1 - (np.square(batch['labels'] - batch['actions']).sum(1).mean() /
                  batch['labels'].var(0).sum())
    loss = regression.regress(self.network, inputs, targets, settings.regression_epochs,
                              settings.regression_batch_size, settings.regression_learning_rate,
                              seed=config.seed + self.round, update_normalizer=False,
                              clipped=True)
    self.round += 1
    # Every round's network is kept (31 KB each): the curve's points can be evaluated again.
    kept = self.run.file(f'policy_round{self.round}.pt')
    self.save_policy(kept)
    row = {'round': self.round, 'labels': self.labels, 'planner_seconds': self.planner_seconds,
           'wall_seconds': self.wall_seconds(), 'labelled_falls': batch['falls'],
           'regression_loss': loss, 'r2_before': before,
           'r2_fit': 1 - loss / targets.var(0).sum()}
    if settings.eval_episodes:
      row.update(self._moving(kept))
    return dict(row, steps=self.labels)

  def _moving(self, path):
    """The network's success and falls on compare's moving-goal protocol."""
    metrics, _ = measure.run_row(path, 'moving', self.settings.eval_episodes,
                                    seed=self.config.seed + 1000, domain=self.config.domain)
    return {'moving_success': metrics['success_rate'], 'moving_falls': metrics['fall_rate']}

  def save_policy(self, path):
    policies.save_network_policy(path, policies.GAUSSIAN, self.network, dict(
        self.metadata, command='goal_velocity', stop_radius=0.0,
        slow_distance=self.settings.slow_distance))
