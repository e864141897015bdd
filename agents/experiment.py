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

# ppo and reinforce train one policy on the task; flat is ppo on goto or walk, the baseline the
# generalising methods are compared with; selector trains a policy over the frozen primitives;
# steer writes the scripted controller over them; block_alternate is Approach 3 of the study.
AGENTS = ('ppo', 'reinforce', 'flat', 'selector', 'steer', 'block_alternate')
GENERAL_TASKS = ('goto', 'walk')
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
  primitives: str = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'pretrained')
  act_every: int = 3  # Control steps each selector choice is held for.
  # Overrides of the learner's config (PPOConfig or ReinforceConfig), e.g. {'num_epochs': 10}.
  learner_overrides: dict = dataclasses.field(default_factory=dict)


# What each agent uses unless told otherwise; REINFORCE's is the original study's.
PRESETS = {
    'ppo': dict(hidden=(128, 128), activation='tanh'),
    'reinforce': dict(hidden=(32, 32, 32), activation='relu'),
    'flat': dict(hidden=(128, 128), activation='tanh'),
    # A discrete choice explores by its entropy; without a bonus it collapses onto one primitive.
    'selector': dict(hidden=(64, 64), activation='tanh', learner=dict(entropy_cost=0.01)),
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
      if kind is tuple:  # Layer sizes, written 256x256 since --learner splits at commas.
        value = tuple(int(v) for v in str(value).replace(',', 'x').split('x') if v)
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
                             activation=config.activation or preset['activation'],
                             learner_overrides=dict(preset.get('learner', {}),
                                                    **config.learner_overrides))


def _check(config):
  if config.agent not in AGENTS:
    raise ValueError(f'Unknown agent {config.agent!r}; valid agents: {list(AGENTS)}.')
  if config.agent in ('flat', 'selector', 'steer') and config.task not in GENERAL_TASKS:
    raise ValueError(f'--agent={config.agent} runs on the general tasks {list(GENERAL_TASKS)}, '
                     f'not {config.task!r}; train primitives with --agent=ppo.')
  if config.act_every < 1:
    raise ValueError(f'act_every must be at least 1, got {config.act_every}.')


def train(config, progress=True):
  """Trains; returns the path of the saved policy. Resumes from the workdir's checkpoint."""
  _check(config)
  workdir = config.workdir or os.path.join('runs', f'{config.task}_{config.agent}_s{config.seed}')
  if config.agent == 'steer':  # Nothing to learn: write the controller's file.
    path = os.path.join(workdir, POLICY)
    policies.save_steer(path, policies.primitive_paths(config.primitives), goal_radius=0.5,
                        metadata={'task': config.task, 'agent': 'steer'})
    return path
  if config.agent == 'block_alternate':
    from agents import block_alternate  # pylint: disable=g-import-not-at-top
    return block_alternate.train(dataclasses.replace(config, workdir=workdir), progress)
  config = _resolved(config)
  learner_config = override(reinforce.ReinforceConfig() if config.agent == 'reinforce' else
                            ppo.PPOConfig(), config.learner_overrides)
  checkpoint_path = os.path.join(workdir, CHECKPOINT)
  if os.path.exists(checkpoint_path) and not config.resume:
    raise ValueError(f'{checkpoint_path} exists: pass --resume to continue that run, or choose '
                     'another --workdir.')
  os.makedirs(workdir, exist_ok=True)
  torch.set_num_threads(1)  # Small networks: threads cost more than they give.

  primitive_paths = None
  if config.agent == 'selector':
    primitive_paths = policies.primitive_paths(config.primitives)
    stacked = policies.stack({task: policies.load_policy(path)
                              for task, path in primitive_paths.items()})
    factory = functools.partial(environments.make_selector_environment, config.domain,
                                config.task, dict(config.task_kwargs), config.seed, stacked,
                                config.act_every)
    info = environments.selector_info
  else:
    factory = functools.partial(environments.make_environment, config.domain, config.task,
                                dict(config.task_kwargs), config.seed)
    info = environments.command_velocity
  env = vector_env.BatchedEnvironment(factory, config.num_envs, config.num_workers, info=info)
  try:
    return _train(config, learner_config, env, workdir, checkpoint_path, progress,
                  primitive_paths)
  finally:
    env.close()


def _train(config, learner_config, env, workdir, checkpoint_path, progress, primitive_paths):
  spec = env.observation_spec()
  keys = environments.default_observation_keys(config.task, spec)
  selector = config.agent == 'selector'
  network_config = networks.NetworkConfig(
      obs_keys=keys, obs_dim=networks.observation_size(spec, keys),
      action_dim=env.action_spec().shape[0], hidden=config.hidden, activation=config.activation,
      noise_obs=config.noise_obs, noise_hidden=config.noise_hidden,
      num_choices=len(primitive_paths) + 1 if selector else 0)

  def save_policy():
    path = os.path.join(workdir, POLICY)
    if selector:
      policies.save_selector(path, learner.policy, primitive_paths, config.act_every, metadata)
    else:
      policies.save_policy(path, learner.policy, metadata)

  if config.agent != 'reinforce':
    adder = adders.RolloutAdder(learner_config.rollout_length)
    # Steps are control steps; a selector step spans act_every of them.
    steps_per_update = (learner_config.rollout_length * config.num_envs *
                        (config.act_every if selector else 1))
    total_updates = config.num_steps // steps_per_update
    learner = ppo.PPOLearner(network_config, adder, learner_config, seed=config.seed,
                             total_updates=max(1, total_updates))
  else:
    adder = adders.RolloutAdder(max(1, learner_config.batch_size // config.num_envs))
    learner = reinforce.ReinforceLearner(network_config, adder, learner_config,
                                         seed=config.seed)

  counter = counting.Counter()
  run_description = {'task': config.task, 'domain': config.domain, 'agent': config.agent,
                     'network': network_config.to_dict(),
                     'act_every': config.act_every if selector else None,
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
  if config.task == 'walk':  # Trained on unit heading commands: on goto, walk at the goal.
    metadata.update(command='direction', stop_radius=0.5)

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
      save_policy()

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
    save_policy()
    episode_logger.close()
    learner_logger.close()
  return os.path.join(workdir, POLICY)
