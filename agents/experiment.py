"""Wires an environment, actor, learner, loggers and checkpoints into one training run."""

import copy
import dataclasses
import functools
import json
import os
import time

import torch

from agents import actors
from agents import adders
from agents import agent as agent_lib
from agents import checkpointing
from agents import counting
from agents import environment_loop
from agents import environments
from agents import loggers
from agents import networks
from agents import policies
from agents import ppo
from agents import reinforce
from agents import vector_env

AGENTS = ('ppo', 'reinforce')
CHECKPOINT = 'checkpoint.pt'
POLICY = 'policy.pt'


@dataclasses.dataclass
class TrainConfig:
  """One training run. Fields left as None take the agent's preset."""
  task: str = 'walk_pos_x'
  domain: str = 'locogen_ant'
  agent: str = 'ppo'
  num_steps: int = 6_000_000
  num_envs: int = 64
  num_workers: int = 2
  seed: int = 0
  workdir: str = ''
  resume: bool = False
  noise_obs: float = 0.0
  noise_hidden: float = 0.0
  hidden: tuple = None
  activation: str = None
  checkpoint_interval: float = 60.0  # Seconds; a kill -9 loses at most this much training.
  eval_episodes: int = 20
  task_kwargs: dict = dataclasses.field(default_factory=dict)
  # Overrides of the learner's config (PPOConfig or ReinforceConfig), e.g. {'num_epochs': 10}.
  learner_overrides: dict = dataclasses.field(default_factory=dict)


# What each agent uses unless told otherwise; REINFORCE's is the original study's.
PRESETS = {
    'ppo': dict(hidden=(128, 128), activation='tanh'),
    'reinforce': dict(hidden=(32, 32, 32), activation='relu'),
}


def override(learner_config, overrides):
  """Returns `learner_config` with fields replaced by `overrides` (name -> value or string)."""
  fields = {f.name: f for f in dataclasses.fields(learner_config)}
  values = {}
  for name, value in overrides.items():
    if name not in fields:
      raise ValueError(f'Unknown {type(learner_config).__name__} field {name!r}; valid fields: '
                       f'{sorted(fields)}.')
    kind = type(getattr(learner_config, name))
    try:
      if kind is bool and isinstance(value, str):
        if value.lower() not in ('true', 'false', '1', '0'):
          raise ValueError(value)
        value = value.lower() in ('true', '1')
      values[name] = kind(value)
    except ValueError:
      raise ValueError(f'{name} must be a {kind.__name__}, got {value!r}.') from None
  return dataclasses.replace(learner_config, **values)


def _resolved(config):
  preset = PRESETS[config.agent]
  return dataclasses.replace(config, hidden=tuple(config.hidden or preset['hidden']),
                             activation=config.activation or preset['activation'])


def train(config, progress=True):
  """Trains; returns the path of the saved policy. Resumes from the workdir's checkpoint."""
  if config.agent not in AGENTS:
    raise ValueError(f'Unknown agent {config.agent!r}; valid agents: {list(AGENTS)}.')
  config = _resolved(config)
  learner_config = override(ppo.PPOConfig() if config.agent == 'ppo' else
                            reinforce.ReinforceConfig(), config.learner_overrides)
  workdir = config.workdir or os.path.join('runs', f'{config.task}_{config.agent}_s{config.seed}')
  checkpoint_path = os.path.join(workdir, CHECKPOINT)
  if os.path.exists(checkpoint_path) and not config.resume:
    raise ValueError(f'{checkpoint_path} exists: pass --resume to continue that run, or choose '
                     'another --workdir.')
  os.makedirs(workdir, exist_ok=True)
  torch.set_num_threads(1)  # Small networks: threads cost more than they give.

  factory = functools.partial(environments.make_environment, config.domain, config.task,
                              dict(config.task_kwargs), config.seed)
  env = vector_env.BatchedEnvironment(factory, config.num_envs, config.num_workers,
                                      info=environments.command_velocity)
  try:
    return _train(config, learner_config, env, workdir, checkpoint_path, progress)
  finally:
    env.close()


def _train(config, learner_config, env, workdir, checkpoint_path, progress):
  spec = env.observation_spec()
  keys = environments.default_observation_keys(config.task, spec)
  network_config = networks.NetworkConfig(
      obs_keys=keys, obs_dim=networks.observation_size(spec, keys),
      action_dim=env.action_spec().shape[0], hidden=config.hidden, activation=config.activation,
      noise_obs=config.noise_obs, noise_hidden=config.noise_hidden)

  if config.agent == 'ppo':
    adder = adders.RolloutAdder(learner_config.rollout_length)
    total_updates = config.num_steps // (learner_config.rollout_length * config.num_envs)
    learner = ppo.PPOLearner(network_config, adder, learner_config, seed=config.seed,
                             total_updates=max(1, total_updates))
  else:
    adder = adders.RolloutAdder(max(1, learner_config.batch_size // config.num_envs))
    learner = reinforce.ReinforceLearner(network_config, adder, learner_config,
                                         seed=config.seed)

  counter = counting.Counter()
  run_description = {'task': config.task, 'domain': config.domain, 'agent': config.agent,
                     'network': network_config.to_dict(),
                     'learner': dataclasses.asdict(learner_config)}
  if config.resume and os.path.exists(checkpoint_path):
    state = checkpointing.load(checkpoint_path)
    if state.get('run') != run_description:
      raise checkpointing.CheckpointError(
          f'{checkpoint_path} belongs to a different run: {state.get("run")}, not '
          f'{run_description}.')
    learner.restore(state['learner'])
    counter.restore(state['counter'])

  checkpointer = checkpointing.Checkpointer(
      checkpoint_path, lambda: {'run': run_description, 'learner': learner.save(),
                                'counter': counter.save(), 'time': time.time()},
      config.checkpoint_interval)
  metadata = {'task': config.task, 'domain': config.domain, 'agent': config.agent,
              'task_kwargs': json.dumps(config.task_kwargs)}

  start_steps = counter.get_counts().get('steps', 0)
  bar = loggers.ProgressBar(config.num_steps, start_steps) if progress else None
  episode_logger = loggers.Dispatcher(
      loggers.CSVLogger(os.path.join(workdir, 'episodes.csv')), bar,
      loggers.make_tensorboard_logger(os.path.join(workdir, 'tb'), 'episodes'))
  learner_logger = loggers.Dispatcher(
      loggers.CSVLogger(os.path.join(workdir, 'learner.csv')),
      loggers.make_tensorboard_logger(os.path.join(workdir, 'tb'), 'learner'))
  started = time.time()

  def on_update(metrics):
    counts = counter.get_counts()
    learner_logger.write(dict(metrics, steps=counts.get('steps', 0),
                              wall_seconds=time.time() - started))
    if checkpointer.maybe_save():
      policies.save_policy(os.path.join(workdir, POLICY), learner.policy, metadata)

  actor = actors.GaussianActor(copy.deepcopy(learner.policy), variable_source=learner,
                               adder=adder, action_spec=env.action_spec())
  agent = agent_lib.Agent(actor, learner, adder, on_update=on_update)
  loop = environment_loop.EnvironmentLoop(env, agent, counter=counter, logger=episode_logger)
  try:
    remaining = config.num_steps - start_steps
    if remaining > 0:
      loop.run(num_steps=remaining)
  finally:
    checkpointer.maybe_save(force=True)
    policies.save_policy(os.path.join(workdir, POLICY), learner.policy, metadata)
    episode_logger.close()
    learner_logger.close()
  return os.path.join(workdir, POLICY)
