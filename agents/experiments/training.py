"""What every learning method's run shares: batched environments, the loop, checkpoints and logs.

A learning method's builder (`builder.Builder`) says how to make its learner, adder and actor;
`run_builder` makes them, and `run_loop` runs them in the environments until the step budget,
checkpointing every `checkpoint_interval` seconds and at the end, logging episodes (and the
progress bar) to episodes.csv and learner steps to learner.csv.

A checkpoint holds the random states too (torch's, numpy's and each environment's), so a resumed
run draws new episodes and samples where the interrupted one left off instead of replaying its
first ones. It does not hold the environments' physics: the episodes in progress at the
checkpoint start again, so a resumed run matches an uninterrupted one in its counters, not bit
for bit.
"""

import copy
import dataclasses
import functools
import inspect
import json
import time

import numpy as np
import torch

from agents import actors
from agents import agent as agent_lib
from agents import environment_loop
from agents import networks
from agents import policies
from agents.envs import environments
from agents.envs import ray_env
from agents.envs import rollout_env
from agents.envs import vector_env
from agents.utils import checkpointing
from agents.utils import counting
from agents.utils import loggers

EPISODES_LOG = 'episodes'


def batched_environment(config, make_environment=None, info=environments.command_velocity):
  """`config.num_envs` environments of the run's task (or made by `make_environment(index)`),
  on `config.num_workers` local processes or, with `config.actors == 'ray'`, on Ray actors.

  The run's own task, where `rollout_env.unsupported` allows it, steps locally in one MuJoCo batch
  on `config.num_workers` threads instead (at least one): the same time steps, faster.
  """
  factory = make_environment or functools.partial(
      environments.make_environment, config.domain, config.task, dict(config.task_kwargs),
      config.seed)
  if config.actors == 'ray':
    return ray_env.RayBatchedEnvironment(factory, config.num_envs, config.num_actors, info=info,
                                         address=config.ray_address)
  if make_environment is None:
    probe = factory(0)
    reason = rollout_env.unsupported(probe, info)
    probe.close()
    if reason is None:
      return rollout_env.RolloutEnvironment(factory, config.num_envs,
                                            max(1, config.num_workers), info=info)
  return vector_env.batched(factory, config.num_envs, config.num_workers, info=info)


def network_config(config, observation_spec, action_size, keys=None):
  """The NetworkConfig of a policy for the run's task: its observation keys (by default the
  task's, `environments.observation_keys`), layers and noise."""
  if keys is None:
    facts = environments.task_facts(config.domain, config.task, config.task_kwargs)
    keys = environments.observation_keys(facts, observation_spec)
  return networks.NetworkConfig(
      obs_keys=tuple(keys), obs_dim=networks.observation_size(observation_spec, keys),
      action_dim=int(action_size), hidden=tuple(config.hidden), activation=config.activation,
      noise_obs=config.noise_obs, noise_hidden=config.noise_hidden)


def policy_metadata(config, run):
  """What a policy file records of the run that made it, its training log included."""
  return {'task': config.task, 'domain': config.domain, 'agent': config.agent,
          'task_kwargs': json.dumps(config.task_kwargs),
          'training_log': run.file(EPISODES_LOG + '.csv')}


def stop_radius(config, facts=None):
  """The goal radius at which a policy of the run's task stops on goto, or None.

  A policy trained on drawn headings walks along a unit command: on goto it is given the unit
  vector to the goal and must be told where to stop (`policies.StopAtGoal`). `facts`: the task's
  facts (`environments.task_facts`), where the caller has them.
  """
  if facts is None:
    facts = environments.task_facts(config.domain, config.task, config.task_kwargs)
  if facts.command == 'heading' and facts.fixed_heading is None:
    return environments.task_facts(config.domain, 'goto').goal_radius
  return None


def _numpy_state(state):
  """A numpy RandomState's state as checkpoint values (tensors and numbers)."""
  _, keys, position, has_gauss, cached = state
  return {'keys': torch.from_numpy(np.asarray(keys, np.int64)), 'position': int(position),
          'has_gauss': int(has_gauss), 'cached_gaussian': float(cached)}


def _numpy_tuple(state):
  return ('MT19937', state['keys'].numpy().astype(np.uint32), state['position'],
          state['has_gauss'], state['cached_gaussian'])


def random_state(environments=()):
  """torch's, numpy's and the environments' random states, for a checkpoint.

  The environments' states are read from their workers; after a failure that left the
  environments unreadable they are left out, and a resumed run reseeds them.
  """
  state = {'torch': torch.get_rng_state(), 'numpy': _numpy_state(np.random.get_state())}
  try:
    state['environments'] = [[None if s is None else _numpy_state(s)
                              for s in environment.random_states()]
                             for environment in environments]
  except Exception:  # pylint: disable=broad-except
    pass
  return state


def restore_random_state(state, environments=()):
  """Continues the random streams `random_state` saved."""
  if not state:
    return
  try:
    torch.set_rng_state(state['torch'])
    np.random.set_state(_numpy_tuple(state['numpy']))
  except (KeyError, TypeError, ValueError, RuntimeError) as e:
    raise checkpointing.CheckpointError(f'The checkpoint\'s random state is invalid ({e}).') from e
  saved = state.get('environments')
  shapes = [environment.num_envs for environment in environments]
  if saved is None or [len(s) for s in saved] != shapes:
    print('note: the checkpoint has no random states for these environments (another '
          '--num_envs?); they start again from --seed.', flush=True)
    return
  for environment, states in zip(environments, saved):
    environment.set_random_states([None if s is None else _numpy_tuple(s) for s in states])


def _set_stage(stage, env):
  env.task.set_stage(stage)


class _Curriculum:
  """Moves the environments' tasks on along their curriculum as the run's steps pass each
  stage's start (`stage_at(steps)`); a resumed run is put back on its stage at once."""

  def __init__(self, environment, stage_at):
    self._environment, self._stage_at, self.stage = environment, stage_at, None

  def update(self, steps):
    stage = int(self._stage_at(steps))
    if stage != self.stage:
      self._environment.call(functools.partial(_set_stage, stage))
      if self.stage is not None:
        print(f'curriculum: stage {stage} from step {steps:,}', flush=True)
      self.stage = stage
    return stage


def run_loop(config, run, environment, learner, make_agent, description, save_policy,
             progress=True, num_threads=1, stage_at=None):
  """Trains until `config.num_steps` control steps; returns the policy file's path.

  Args:
    config: The TrainConfig.
    run: The RunDirectory.
    environment: The (batched) environment to act in.
    learner: A core.Learner; its `save()`/`restore()` state is checkpointed.
    make_agent: `on_update -> core.Actor` that acts, feeds and steps `learner`, and calls
      `on_update(metrics)` after every learner step.
    description: What defines the run; a checkpoint made with another is refused.
    save_policy: `() -> None`, writes the policy file (after each checkpoint and at the end).
    progress: Whether to show the progress bar.
    num_threads: torch's threads; small networks updated on small batches are fastest on one.
    stage_at: `steps -> stage` of the task's curriculum (`builder.Builder.stage_at`), or None.
  """
  torch.set_num_threads(num_threads)
  counter = counting.Counter()
  state = run.restore(description) or {}
  batched = [environment] if hasattr(environment, 'random_states') else []
  if state:
    learner.restore(state['learner'])
    counter.restore(state['counter'])
    restore_random_state(state.get('random'), batched)
  updates = [int(state.get('updates', (state.get('learner') or {}).get('num_updates', 0)))]
  start_steps = counter.get_counts().get('steps', 0)
  bar = loggers.ProgressBar(config.num_steps, start_steps) if progress else None
  if bar is not None:
    bar.restore(state.get('progress'))
  episode_logger = run.logger(EPISODES_LOG, bar)
  learner_logger = run.logger('learner')
  started = time.time() - float(state.get('wall_seconds', 0.0))  # Continues across resumes.
  checkpointer = run.checkpointer(
      description, lambda: {'learner': learner.save(), 'counter': counter.save(),
                            'updates': updates[0], 'time': time.time(),
                            'wall_seconds': time.time() - started,
                            'random': random_state(batched),
                            'progress': bar.state() if bar is not None else {}},
      config.checkpoint_interval)

  curriculum = None if stage_at is None else _Curriculum(environment, stage_at)
  if curriculum is not None:
    curriculum.update(start_steps)

  def on_update(metrics):
    updates[0] += 1
    steps = counter.get_counts().get('steps', 0)
    if curriculum is not None:  # The stage the next rollout is collected on, in the log.
      metrics = dict(metrics, stage=curriculum.update(steps))
    learner_logger.write(dict(metrics, steps=steps, wall_seconds=time.time() - started))
    if checkpointer.maybe_save():
      save_policy()

  agent = make_agent(on_update)
  loop = environment_loop.EnvironmentLoop(environment, agent, counter=counter,
                                          logger=episode_logger)
  try:
    remaining = config.num_steps - start_steps
    if remaining > 0:
      loop.run(num_steps=remaining)
  finally:
    agent.finish()  # An update still in flight ends before the learner is saved.
    checkpointer.maybe_save(force=True)
    save_policy()
    episode_logger.close()
    learner_logger.close()
  return run.policy_path


def initialize_policy(policy, path, log_std=None):
  """Loads the network of the policy file at `path` into `policy` (fine-tuning starts from it);
  returns the file's SHA-256, which the run's description records. The two networks must be
  the same: observation keys, sizes and layers, except that the run's may read more
  observations after the file's (a terrain task's `height_scan`): its first layer is then
  widened, with zero weights on the new inputs, so that it starts acting as the file does.

  `log_std`, if given, replaces the loaded policy's exploration log-std. A trained primitive's
  has shrunk (to about 0.06), too little to find new behaviour, such as recovering from another
  primitive's stride.
  """
  path = policies.resolve(path)  # A pretrained name (walk_takeover) or a path.
  loaded = policies.network_of(policies.load_policy(path))
  if loaded is None:
    raise ValueError(f'--init_policy {path} holds no single network to start from.')
  if loaded.config == policy.config:
    policy.load_state_dict(loaded.state_dict())
  elif widens(loaded.config, policy.config):
    policy.load_state_dict(widened_state(loaded, policy))
  else:
    raise ValueError(f'--init_policy {path} has the network {loaded.config}, not this '
                     f"run's {policy.config}; match --network and the task's observations (a "
                     'run may only add observations after the file\'s, such as height_scan).')
  if log_std is not None:
    if not isinstance(getattr(policy, 'log_std', None), torch.nn.Parameter):
      raise ValueError('--init_log_std is for policies with a learned log-std (ppo, reinforce, '
                       'flat).')
    with torch.no_grad():
      policy.log_std.fill_(float(log_std))
  return policies.sha256(path)


def widens(old, new):
  """Whether a network of NetworkConfig `new` is one of `old` reading more observations after
  `old`'s, with every other field the same."""
  count = len(old.obs_keys)
  return (tuple(new.obs_keys[:count]) == tuple(old.obs_keys) and new.obs_dim > old.obs_dim and
          dataclasses.replace(new, obs_keys=old.obs_keys, obs_dim=old.obs_dim) == old)


def widened_state(loaded, policy):
  """`loaded`'s state dict for `policy`, whose inputs are `loaded`'s and more after them (see
  `widens`): the first layer's weights on the new inputs are zero, so it acts as `loaded`
  does; their normaliser starts at mean 0, variance 1, and learns their statistics in training."""
  old, new = loaded.config.obs_dim, policy.config.obs_dim
  state = policy.state_dict()
  for name, value in loaded.state_dict().items():
    target = state[name]
    if target.shape == value.shape:
      state[name] = value.clone()
    elif name.endswith(('normalizer.mean', 'normalizer.var')):
      state[name] = torch.cat([value, target[old:].new_full((new - old,), 0.0 if name.endswith(
          'mean') else 1.0)])
    elif value.dim() == 2 and value.shape[1] == old and target.shape == (value.shape[0], new):
      state[name] = torch.cat([value, value.new_zeros(value.shape[0], new - old)], 1)
    else:
      raise ValueError(f'cannot widen {name} from {tuple(value.shape)} to {tuple(target.shape)}.')
  return state


def on_policy_agent(learner, adder, action_spec, overlap=False, seed=0):
  """`make_agent` for `run_loop`: a GaussianActor that steps `learner` when `adder` is full;
  with `overlap`, while it collects the next rollout (agent.OverlappingAgent).

  The overlapping actor samples from its own generator, seeded with `seed`: the learner's thread
  draws its minibatches from torch's global one, and two threads sharing it would make the run
  depend on their timing.
  """
  if overlap:
    config = learner.network_config
    if config.noise_obs or config.noise_hidden:
      raise ValueError('--overlap cannot inject observation or hidden noise: the actor would draw '
                       "it from torch's global generator, which the learner's thread shares.")
    if 'generator' not in inspect.signature(learner.policy.sample).parameters:
      raise ValueError(f'--overlap needs a policy that samples from a generator of its own; '
                       f'{type(learner.policy).__name__} does not.')

  def make_agent(on_update):
    generator = torch.Generator().manual_seed(seed) if overlap else None
    actor = actors.GaussianActor(copy.deepcopy(learner.policy), variable_source=learner,
                                 adder=adder, action_spec=action_spec, generator=generator)
    make = agent_lib.OverlappingAgent if overlap else agent_lib.Agent
    return make(actor, learner, adder, on_update=on_update)
  return make_agent


def run_builder(config, run, builder, progress=True):
  """Trains the policy of a learning method's `builder` (a builder.Builder); returns the policy
  file's path."""
  if builder.task_kwargs is not None:
    config = dataclasses.replace(config, task_kwargs=builder.task_kwargs)
  environment = batched_environment(config, builder.make_environment, builder.info)
  try:
    action_spec, observation_spec = environment.action_spec(), environment.observation_spec()
    # The task's facts, once: the network's observations and the policy's stop on goto read them.
    facts = environments.task_facts(config.domain, config.task, config.task_kwargs)
    keys = builder.keys
    if keys is None:
      keys = environments.observation_keys(facts, observation_spec)
    network = network_config(config, observation_spec, action_spec.shape[0], keys)
    if builder.network is not None:
      network = builder.network(network)
    learner, adder = builder.make_learner(network, builder.act_every or 1)
    describe = builder.describe or (lambda settings: {
        'act_every': builder.act_every, 'learner': dataclasses.asdict(settings)})
    description = {'task': config.task, 'domain': config.domain, 'agent': config.agent,
                   'network': network.to_dict(), **describe(builder.settings)}
    if config.task_kwargs:
      description['task_kwargs'] = json.dumps(config.task_kwargs, sort_keys=True)
    if config.init_policy:
      description['init_policy'] = initialize_policy(learner.policy, config.init_policy,
                                                     config.init_log_std)
      if config.init_log_std is not None:
        description['init_log_std'] = config.init_log_std
    metadata = policy_metadata(config, run)
    save_policy = builder.save_policy or functools.partial(policies.save_policy,
                                                           stop_at_goal=stop_radius(config, facts))
    if builder.make_agent is None:
      make_agent = on_policy_agent(learner, adder, action_spec, config.overlap, config.seed)
    else:
      make_agent = builder.make_agent(learner, adder, action_spec, run)
    return run_loop(config, run, environment, learner, make_agent, description,
                    lambda: save_policy(run.policy_path, learner.policy, metadata), progress,
                    builder.num_threads, builder.stage_at)
  finally:
    environment.close()
