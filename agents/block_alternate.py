"""`block_alternate`: Approach 3 of the original study, a general policy distilled from primitives.

  warm start: regress the general policy pi(s, command) onto the pretrained primitives' actions.
  repeat num_cycles times:
    for each primitive task i: improve pi_i by PPO on  r_i - penalty * ||a_pi(s) - a_i||^2,
                               recording (s, a_i) pairs on the states it visits;
    regress pi onto the (s, a_i) data of all primitives (mean squared error).

The penalty pulls every primitive towards what the general policy does, so that the primitives
become mutually consistent and pi can fit them all; the regression pulls pi towards them. The
command is the egocentric unit heading of each walk task, so pi learns walk-along-command. On goto
it is given the unit vector to the goal and stands still within the goal radius (see
`policies.save_policy`), because no primitive ever showed it how to stop.

A checkpoint is written after every phase (one primitive's RL, or a regression), with the data
of the cycle in progress, so `--resume` after a kill loses at most one phase.
"""

import dataclasses
import functools
import os
import time

import numpy as np
import torch

from agents import actors
from agents import adders
from agents import agent as agent_lib
from agents import checkpointing
from agents import counting
from agents import environment_loop
from agents import environments
from agents import experiment
from agents import loggers
from agents import networks
from agents import policies
from agents import ppo
from agents import vector_env

CHECKPOINT = 'checkpoint.pt'
POLICY = 'policy.pt'
TARGETS = ('mean', 'sample')


@dataclasses.dataclass
class BlockAlternateConfig:
  num_cycles: int = 3
  rl_steps: int = 250_000  # Control steps of PPO per primitive per cycle.
  penalty: float = 0.1  # lambda in r_i - lambda * ||a_pi - a_i||^2 (actions are in [-1, 1]^8).
  # What pi regresses onto: 'mean' (pi_i's deterministic action at each visited state) or
  # 'sample' (the exploratory action pi_i took there).
  regression_target: str = 'mean'
  samples_per_primitive: int = 40_000  # The latest (s, a_i) pairs kept per primitive.
  regression_epochs: int = 30
  regression_batch_size: int = 1024
  regression_learning_rate: float = 1e-3
  rl_learning_rate: float = 1e-4  # Fine-tuning: smaller steps than training from scratch.
  general_hidden: tuple = (128, 128)  # Same as the primitives; a policy file of ~90 KB.
  stop_radius: float = 0.5  # On goto, pi stands still this close to the goal.

  def validate(self):
    if self.regression_target not in TARGETS:
      raise ValueError(f'regression_target must be one of {list(TARGETS)}, got '
                       f'{self.regression_target!r}.')
    if self.penalty < 0 or self.num_cycles < 0 or self.rl_steps < 0:
      raise ValueError('penalty, num_cycles and rl_steps must be non-negative.')
    if self.samples_per_primitive < 1:
      raise ValueError('samples_per_primitive must be positive.')
    if self.num_cycles > 0 and self.rl_steps < 1:
      raise ValueError('rl_steps must be positive when num_cycles is.')


def penalty(primitive_actions, general_actions, weight):
  """weight * ||a_pi - a_i||^2 per row: the cost a primitive pays for disagreeing with pi."""
  return weight * np.sum((np.asarray(primitive_actions) - np.asarray(general_actions)) ** 2, -1)


class PenalizedActor(actors.GaussianActor):
  """A primitive's actor whose adder sees r_i - penalty * ||a_pi(s) - a_i||^2, and which records
  (pi's inputs, target action) pairs on the states it visits. Loggers still see r_i."""

  def __init__(self, policy, general, weight, target='mean', capacity=40_000, **kwargs):
    super().__init__(policy, **kwargs)
    self._general, self._weight, self._target = general, weight, target
    self._capacity = capacity
    self._inputs, self._targets, self._count = [], [], 0
    self._cost = 0.0
    self._valid = None
    self.mean_cost = float('nan')

  @torch.no_grad()
  def select_action(self, observation):
    action = super().select_action(observation)
    general_inputs = networks.flatten_observation(observation, self._general.config.obs_keys)
    general_action = self._general(torch.from_numpy(general_inputs)).clamp(-1, 1).numpy()
    # The unclipped sample: with the clipped action, clipping would bias the optimum mean away
    # from a_pi near the action bounds.
    self._cost = penalty(self._sample, general_action, self._weight)
    target = (np.clip(self._policy(torch.from_numpy(self._extras['observation'])).numpy(), -1, 1)
              if self._target == 'mean' else action)
    valid = np.ones(len(action), bool) if self._valid is None else self._valid
    self._inputs.append(general_inputs[valid])
    self._targets.append(np.asarray(target, np.float32)[valid])
    self._count += int(valid.sum())
    while self._count - len(self._inputs[0]) >= self._capacity:  # Drop what is no longer kept.
      self._count -= len(self._inputs.pop(0))
      self._targets.pop(0)
    return action

  def observe_first(self, timestep):
    self._valid = np.asarray(timestep.step_type) != 2  # StepType.LAST: the action is ignored.
    super().observe_first(timestep)

  def observe(self, action, next_timestep):
    self._valid = np.asarray(next_timestep.step_type) != 2
    self.mean_cost = float(np.mean(self._cost))
    super().observe(action, next_timestep._replace(reward=next_timestep.reward - self._cost))

  def data(self):
    """The latest `capacity` (inputs, targets) pairs, as float32 arrays."""
    inputs, targets = np.concatenate(self._inputs), np.concatenate(self._targets)
    return inputs[-self._capacity:], targets[-self._capacity:]


def regress(policy, inputs, targets, epochs, batch_size, learning_rate, seed=0):
  """Fits `policy`'s mean to `targets` by minibatch MSE; returns the last epoch's mean loss."""
  inputs, targets = torch.as_tensor(inputs), torch.as_tensor(targets)
  policy.normalizer.update(inputs)
  optimizer = torch.optim.Adam(policy.mean.parameters(), lr=learning_rate)
  generator = torch.Generator().manual_seed(seed)
  policy.train()
  loss_sum = 0.0
  for _ in range(epochs):
    loss_sum, batches = 0.0, 0
    for index in torch.randperm(len(inputs), generator=generator).split(batch_size):
      loss = (policy(inputs[index]) - targets[index]).pow(2).sum(-1).mean()
      optimizer.zero_grad()
      loss.backward()
      optimizer.step()
      loss_sum, batches = loss_sum + loss.item(), batches + 1
  policy.eval()
  return loss_sum / max(batches, 1)


def train(config, progress=True):
  """Runs block-alternate training for a TrainConfig; returns the general policy's path."""
  settings = experiment.override(BlockAlternateConfig(), config.learner_overrides)
  settings.validate()
  workdir = config.workdir
  os.makedirs(workdir, exist_ok=True)
  checkpoint_path = os.path.join(workdir, CHECKPOINT)
  if os.path.exists(checkpoint_path) and not config.resume:
    raise ValueError(f'{checkpoint_path} exists: pass --resume to continue that run, or choose '
                     'another --workdir.')
  torch.set_num_threads(1)
  paths = policies.primitive_paths(config.primitives)
  pretrained = {task: policies.load_policy(path) for task, path in paths.items()}
  envs = {task: vector_env.BatchedEnvironment(
      functools.partial(environments.make_environment, config.domain, task, {}, config.seed + i),
      config.num_envs, config.num_workers, info=environments.command_velocity)
          for i, task in enumerate(paths)}
  try:
    return _train(config, settings, workdir, checkpoint_path, pretrained, envs, progress)
  finally:
    for env in envs.values():
      env.close()


def _train(config, settings, workdir, checkpoint_path, pretrained, envs, progress):
  tasks = list(envs)
  spec = envs[tasks[0]].observation_spec()
  general_keys = tuple(spec)  # Proprioception and the command.
  general = networks.GaussianPolicy(networks.NetworkConfig(
      obs_keys=general_keys, obs_dim=networks.observation_size(spec, general_keys),
      action_dim=envs[tasks[0]].action_spec().shape[0], hidden=tuple(settings.general_hidden),
      activation='tanh'))
  general.eval()
  learner_config = dataclasses.replace(ppo.PPOConfig(), learning_rate=settings.rl_learning_rate,
                                       anneal_learning_rate=False)
  learners, actor_adders = {}, {}
  for i, task in enumerate(tasks):
    adder = adders.RolloutAdder(learner_config.rollout_length)
    learner = ppo.PPOLearner(pretrained[task].policy.config, adder, learner_config,
                             seed=config.seed + i)
    learner.policy.load_state_dict(pretrained[task].policy.state_dict())
    learners[task], actor_adders[task] = learner, adder

  phases = [(cycle, task) for cycle in range(settings.num_cycles + 1) for task in tasks]
  description = {'agent': 'block_alternate', 'tasks': tasks,
                 'settings': {k: list(v) if isinstance(v, tuple) else v
                              for k, v in dataclasses.asdict(settings).items()}}
  counter = counting.Counter()
  done, data = 0, {}
  if config.resume and os.path.exists(checkpoint_path):
    state = checkpointing.load(checkpoint_path)
    if state.get('run') != description:
      raise checkpointing.CheckpointError(f'{checkpoint_path} belongs to a different run: '
                                          f'{state.get("run")}, not {description}.')
    general.load_state_dict(state['general'])
    for task in tasks:
      learners[task].restore(state['learners'][task])
    counter.restore(state['counter'])
    done = int(state['phases_done'])
    data = {task: (pair[0].numpy(), pair[1].numpy()) for task, pair in state['data'].items()}

  def save(phases_done):
    checkpointing.save({
        'run': description, 'general': general.state_dict(), 'phases_done': phases_done,
        'learners': {task: learner.save() for task, learner in learners.items()},
        'counter': counter.save(), 'time': time.time(),
        'data': {t: (torch.from_numpy(x), torch.from_numpy(y)) for t, (x, y) in data.items()}},
                       checkpoint_path)
    policies.save_policy(os.path.join(workdir, POLICY), general, {
        'task': config.task, 'agent': 'block_alternate', 'command': 'direction',
        'stop_radius': settings.stop_radius, 'primitives': tasks})

  collect_steps = -(-settings.samples_per_primitive // config.num_envs)  # Ceiling division.
  total = len(tasks) * (settings.num_cycles * settings.rl_steps + collect_steps * config.num_envs)
  bar = loggers.ProgressBar(total, counter.get_counts().get('steps', 0)) if progress else None
  log = loggers.Dispatcher(loggers.CSVLogger(os.path.join(workdir, 'block_alternate.csv')))
  try:
    for index in range(done, len(phases)):
      cycle, task = phases[index]
      learner = learners[task]
      actor = PenalizedActor(learner.policy, general, settings.penalty,
                             settings.regression_target, settings.samples_per_primitive,
                             variable_source=learner, adder=actor_adders[task],
                             action_spec=envs[task].action_spec())
      actor_adders[task].reset()
      if cycle == 0:  # Warm start: record the pretrained primitive; nothing learns.
        loop = environment_loop.EnvironmentLoop(envs[task], actor, counter=counter, logger=bar,
                                                should_update=False)
        results = loop.run(num_steps=collect_steps * config.num_envs)
      else:
        agent = agent_lib.Agent(actor, learner, actor_adders[task])
        loop = environment_loop.EnvironmentLoop(envs[task], agent, counter=counter, logger=bar)
        results = loop.run(num_steps=settings.rl_steps)
      data[task] = actor.data()
      row = {'cycle': cycle, 'task': task, 'steps': counter.get_counts().get('steps', 0),
             'episodes': len(results), 'penalty': actor.mean_cost,
             'episode_return': float(np.mean([r['episode_return'] for r in results]))
                               if results else float('nan'),
             'speed': float(np.mean([r['speed'] for r in results])) if results else float('nan'),
             'regression_loss': float('nan')}
      if task == tasks[-1]:  # The cycle's last primitive: fit pi to all of them.
        inputs = np.concatenate([data[t][0] for t in tasks])
        targets = np.concatenate([data[t][1] for t in tasks])
        row['regression_loss'] = regress(
            general, inputs, targets, settings.regression_epochs,
            settings.regression_batch_size, settings.regression_learning_rate,
            seed=config.seed + cycle)
        data = {}
      log.write(row)
      if progress:
        print(f'\ncycle {cycle} {task}: ' + ', '.join(
            f'{k} {v:.3g}' for k, v in row.items() if isinstance(v, float)), flush=True)
      save(index + 1)
  finally:
    log.close()
    if bar is not None:
      bar.close()
  if not os.path.exists(os.path.join(workdir, POLICY)):
    save(len(phases))
  return os.path.join(workdir, POLICY)
