"""`block_alternate`: Approach 3 of the original study, a general policy distilled from primitives.

  warm start: regress the general policy pi(s, command) onto the pretrained primitives' actions.
  repeat num_cycles times:
    for each primitive task i: improve pi_i by PPO on  r_i - penalty * ||a_pi(s) - a_i||^2,
                               recording (s, a_i) pairs on the states it visits;
    regress pi onto the (s, a_i) data of all primitives (mean squared error).

The penalty pulls every primitive towards what the general policy does, so that the primitives
become mutually consistent and pi can fit them all; the regression pulls pi towards them. The
command is the egocentric unit heading of each walk task, so pi learns walk-along-command. On goto
it runs through `policies.StopAtGoal` (recorded in its file): it is given the unit vector to the
goal and stands still within the goal radius, because no primitive ever showed it how to stop.

A checkpoint is written after every phase (one primitive's RL, or a regression), with the data
of the cycle in progress and every random state, so `--resume` after a kill loses at most one
phase. Every phase starts its environments afresh, so a resumed run is the uninterrupted one bit
for bit.
"""

import dataclasses
import functools
import time

import numpy as np
import torch

from agents import actors
from agents import adders
from agents import agent as agent_lib
from agents import environment_loop
from agents import networks
from agents import policies
from agents.envs import environments
from agents.envs import observations
from agents.experiments import overrides
from agents.experiments import phased
from agents.experiments import training
from agents.learners import ppo
from agents.learners import regression
from agents.policies import primitives
from agents.utils import counting

NAME = 'block_alternate'
HELP = 'Approach 3 of the study: primitives and a general policy, trained in turn'
TASKS = ('goto', 'walk')
PRESET = {}
CONTROLLERS = {'block_alternate': 'goto_block_alternate.pt'}
RAY = True  # Its primitives' environments (training.batched_environment).
LOG = 'block_alternate'
TARGETS = ('mean', 'sample')
ORIENTATIONS = ('world', 'tilt')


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
  # What pi sees of the torso's orientation: 'world' (the whole matrix, as the primitives of
  # one network each did) or 'tilt' (`observations.torso_gravity`, no yaw): with the command in
  # the yaw frame, pi then sees every heading alike, as the takeover primitives do.
  general_orientation: str = 'world'

  def validate(self):
    if self.general_orientation not in ORIENTATIONS:
      raise ValueError(f'general_orientation must be one of {list(ORIENTATIONS)}, got '
                       f'{self.general_orientation!r}.')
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


def penalized_adder(adder, primitive, general, weight, target, capacity):
  """`adder` fed r_i - weight * ||a_pi(s) - a_i||^2, behind a recorder of pi's training pairs.

  The penalty uses the unclipped sample a_i: with the clipped action, clipping would bias the
  optimum mean away from a_pi near the action bounds. The recorder keeps (pi's inputs at s, the
  target: pi_i's deterministic action at s, or the sample it took there).
  """
  general_keys = general.config.obs_keys

  @torch.no_grad()
  def general_action(observation):
    inputs = torch.from_numpy(observations.flatten(observation, general_keys))
    return general(inputs).clamp(-1, 1).numpy()

  @torch.no_grad()
  def pair(observation, action, extras):
    if target == 'mean':
      action = primitive(torch.from_numpy(extras['observation'])).clamp(-1, 1).numpy()
    return observations.flatten(observation, general_keys), action

  shaped = adders.RewardShapingAdder(
      adder, lambda observation, action: penalty(action, general_action(observation), weight))
  return adders.RecordingAdder(shaped, pair, capacity), shaped


class Learner(phased.Learner):
  """pi and a PPO learner per primitive; a phase is one primitive's RL (in cycle 0, a recording
  of it), and the cycle's last phase ends with pi's regression onto them all."""
  LOG = LOG

  def __init__(self, config, run, resources):
    super().__init__(config, run)
    self.settings = settings = overrides.settings(config, BlockAlternateConfig())
    settings.validate()
    paths = policies.primitive_paths(config.primitives, primitives.PRIMITIVE_TASKS)
    # A primitive of a fixed heading is its network, run here on its own task, whose command is
    # that heading.
    pretrained = {task: policies.without_fixed_heading(policies.load_policy(path))
                  for task, path in paths.items()}
    self.envs = {}
    for i, task in enumerate(paths):
      self.envs[task] = training.batched_environment(config, functools.partial(
          environments.make_environment, config.domain, task, {}, config.seed + i))
      resources.callback(self.envs[task].close)
    self.tasks = tasks = list(self.envs)
    spec = self.envs[tasks[0]].observation_spec()
    general_keys = tuple(spec)  # Proprioception and the command.
    if settings.general_orientation == 'tilt':
      general_keys = tuple('torso_gravity' if k == 'torso_orientation' else k
                           for k in general_keys)
    self.general = networks.GaussianPolicy(networks.NetworkConfig(
        obs_keys=general_keys, obs_dim=networks.observation_size(spec, general_keys),
        action_dim=self.envs[tasks[0]].action_spec().shape[0],
        hidden=tuple(settings.general_hidden), activation='tanh'))
    self.general.eval()
    learner_config = dataclasses.replace(ppo.PPOConfig(), learning_rate=settings.rl_learning_rate,
                                         anneal_learning_rate=False)
    self.learners, self.rollouts = {}, {}
    for i, task in enumerate(tasks):
      rollout = adders.RolloutAdder(learner_config.rollout_length)
      learner = ppo.PPOLearner(pretrained[task].policy.config, rollout, learner_config,
                               seed=config.seed + i)
      learner.policy.load_state_dict(pretrained[task].policy.state_dict())
      self.learners[task], self.rollouts[task] = learner, rollout

    self.phases = [(cycle, task) for cycle in range(settings.num_cycles + 1) for task in tasks]
    self.num_phases = len(self.phases)
    self.description = {'agent': NAME, 'tasks': tasks,
                        'settings': {k: list(v) if isinstance(v, tuple) else v
                                     for k, v in dataclasses.asdict(settings).items()}}
    self.metadata['primitives'] = tasks
    self.counter = counting.Counter()
    self.phases_done, self.data = 0, {}
    self.radius = environments.task_facts(config.domain, 'goto').goal_radius
    self.collect_steps = -(-settings.samples_per_primitive // config.num_envs)  # Ceiling division.

  def restore(self, state):
    self.general.load_state_dict(state['general'])
    for task in self.tasks:
      self.learners[task].restore(state['learners'][task])
    self.counter.restore(state['counter'])
    self.phases_done = int(state['phases_done'])
    self.data = {task: (pair[0].numpy(), pair[1].numpy()) for task, pair in state['data'].items()}
    training.restore_random_state(state.get('random'), list(self.envs.values()))
    return self.phases_done

  def save(self):
    return {
        'general': self.general.state_dict(), 'phases_done': self.phases_done,
        'learners': {task: learner.save() for task, learner in self.learners.items()},
        'counter': self.counter.save(), 'time': time.time(),
        'updates': sum(learner.num_updates for learner in self.learners.values()),
        'random': training.random_state(list(self.envs.values())),
        'data': {t: (torch.from_numpy(x), torch.from_numpy(y)) for t, (x, y) in self.data.items()}}

  def progress(self):
    settings = self.settings
    total = len(self.tasks) * (settings.num_cycles * settings.rl_steps +
                               self.collect_steps * self.config.num_envs)
    return self.counter.get_counts().get('steps', 0), total

  def step(self, index, bar, checkpoint):
    del checkpoint  # A phase resumes from its start.
    settings, counter = self.settings, self.counter
    cycle, task = self.phases[index]
    learner, env = self.learners[task], self.envs[task]
    self.rollouts[task].reset()
    recorder, shaped = penalized_adder(self.rollouts[task], learner.policy, self.general,
                                       settings.penalty, settings.regression_target,
                                       settings.samples_per_primitive)
    actor = actors.GaussianActor(learner.policy, variable_source=learner, adder=recorder,
                                 action_spec=env.action_spec())
    if cycle == 0:  # Warm start: record the pretrained primitive; nothing learns.
      loop = environment_loop.EnvironmentLoop(env, actor, counter=counter, logger=bar,
                                              should_update=False)
      results = loop.run(num_steps=self.collect_steps * self.config.num_envs)
    else:
      agent = agent_lib.Agent(actor, learner, self.rollouts[task])
      loop = environment_loop.EnvironmentLoop(env, agent, counter=counter, logger=bar)
      results = loop.run(num_steps=settings.rl_steps)
    self.data[task] = recorder.data()
    row = {'cycle': cycle, 'task': task, 'steps': counter.get_counts().get('steps', 0),
           'episodes': len(results), 'penalty': shaped.mean_cost,
           'episode_return': _mean([r['episode_return'] for r in results]),
           'speed': _mean([r['speed'] for r in results]),
           'regression_loss': float('nan')}
    if task == self.tasks[-1]:  # The cycle's last primitive: fit pi to all of them.
      inputs = np.concatenate([self.data[t][0] for t in self.tasks])
      targets = np.concatenate([self.data[t][1] for t in self.tasks])
      row['regression_loss'] = regression.regress(
          self.general, inputs, targets, settings.regression_epochs,
          settings.regression_batch_size, settings.regression_learning_rate,
          seed=self.config.seed + cycle)
      self.data = {}
    self.phases_done = index + 1
    return row

  def save_policy(self, path):
    # pi learned walk-along-command from the walk primitives; on goto it must be told to stop.
    policies.save_policy(path, self.general, self.metadata, stop_at_goal=self.radius)


def _mean(values):
  return float(np.mean(values)) if values else float('nan')
