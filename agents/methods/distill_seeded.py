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
import time

import numpy as np
import torch

from agents import networks
from agents import policies
from agents.comparison import runner as comparison
from agents.experiments import overrides
from agents.experiments import training
from agents.learners import regression
from agents.planning import labels as labels_lib
from agents.utils import loggers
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


def _save(run, network, metadata, settings, path=None):
  policies.save_network_policy(path or run.policy_path, policies.GAUSSIAN, network, dict(
      metadata, command='goal_velocity', stop_radius=0.0, slow_distance=settings.slow_distance))


def _moving(run, config, settings):
  """The saved network's success and falls on compare's moving-goal protocol."""
  metrics, _ = comparison.run_row(run.policy_path, 'moving', settings.eval_episodes,
                                  seed=config.seed + 1000, domain=config.domain)
  return {'moving_success': metrics['success_rate'], 'moving_falls': metrics['fall_rate']}


def train(config, run, progress=True):
  settings = overrides.settings(config, DistillSeededConfig())
  settings.validate()
  torch.set_num_threads(1)
  start_path = config.init_policy or os.path.join(config.primitives, START)
  network = _start_network(start_path)
  description = {'task': config.task, 'domain': config.domain, 'agent': NAME,
                 'network': network.config.to_dict(), 'start': policies.sha256(start_path),
                 'settings': dict(dataclasses.asdict(settings), rounds=None)}
  window, round_number, labels, wall, planner_seconds = [], 0, 0, 0.0, 0.0
  state = run.restore(description)
  if state is not None:
    network.load_state_dict(state['policy'])
    window = [(x.numpy(), y.numpy()) for x, y in zip(state['inputs'], state['targets'])]
    round_number, labels = int(state['round']), int(state['labels'])
    wall = float(state['wall_seconds'])
    planner_seconds = float(state['planner_seconds'])
  metadata = dict(training.policy_metadata(config, run), training_log=run.file(LOG + '.csv'),
                  init_policy=repository.recorded_path(start_path))
  started = time.time() - wall

  def checkpoint_state():
    return {'policy': network.state_dict(), 'round': round_number, 'updates': round_number,
            'labels': labels, 'counter': {'steps': labels},
            'wall_seconds': time.time() - started, 'planner_seconds': planner_seconds,
            'inputs': [torch.from_numpy(x) for x, _ in window],
            'targets': [torch.from_numpy(y) for _, y in window]}

  checkpointer = run.checkpointer(description, checkpoint_state, config.checkpoint_interval)
  log = run.logger(LOG)
  pool = collectors(config, network.config, settings)
  bar = loggers.ProgressBar(settings.rounds, round_number) if progress else None
  try:
    if state is None and settings.eval_episodes:  # The start network's row: the curve's origin.
      _save(run, network, metadata, settings)
      log.write(dict(round=0, labels=0, planner_seconds=0.0, wall_seconds=time.time() - started,
                     **_moving(run, config, settings), steps=0))
    while round_number < settings.rounds:
      first = round_number * settings.episodes_per_round
      batch = pool.collect(network.state_dict(), range(first, first + settings.episodes_per_round))
      planner_seconds += batch['planner_seconds']
      labels += batch['steps']
      window = (window + [(batch['inputs'], batch['labels'])])[-settings.window:]
      inputs = np.concatenate([x for x, _ in window])
      targets = np.concatenate([y for _, y in window])
      # The share of the new labels' variance that the network's own actions already explain.
      before = 1 - (np.square(batch['labels'] - batch['actions']).sum(1).mean() /
                    batch['labels'].var(0).sum())
      loss = regression.regress(network, inputs, targets, settings.regression_epochs,
                                settings.regression_batch_size,
                                settings.regression_learning_rate, seed=config.seed + round_number,
                                update_normalizer=False, clipped=True)
      round_number += 1
      _save(run, network, metadata, settings)
      # Every round's network is kept (31 KB each): the curve's points can be evaluated again.
      _save(run, network, metadata, settings, run.file(f'policy_round{round_number}.pt'))
      row = {'round': round_number, 'labels': labels, 'planner_seconds': planner_seconds,
             'wall_seconds': time.time() - started, 'labelled_falls': batch['falls'],
             'regression_loss': loss, 'r2_before': before,
             'r2_fit': 1 - loss / targets.var(0).sum()}
      if settings.eval_episodes:
        row.update(_moving(run, config, settings))
      log.write(dict(row, steps=labels))
      checkpointer.maybe_save(force=True)
      if bar is not None:
        bar.write({'steps': round_number})
        print('\n' + ', '.join(f'{k} {v:.3g}' for k, v in row.items()), flush=True)
  finally:
    checkpointer.maybe_save(force=True)
    _save(run, network, metadata, settings)
    pool.close()
    log.close()
    if bar is not None:
      bar.close()
  return run.policy_path
