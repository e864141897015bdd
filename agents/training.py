"""What every learning method's run shares: batched environments, the loop, checkpoints and logs.

A method builds its learner, adder and actor; `run_loop` then runs them in the environments until
the step budget, checkpointing every `checkpoint_interval` seconds and at the end, logging
episodes (and the progress bar) to episodes.csv and learner steps to learner.csv.
"""

import copy
import dataclasses
import functools
import json
import time

import torch

from agents import actors
from agents import agent as agent_lib
from agents import counting
from agents import environment_loop
from agents import environments
from agents import loggers
from agents import networks
from agents import policies
from agents import vector_env

EPISODES_LOG = 'episodes'


def batched_environment(config, make_environment=None, info=environments.command_velocity):
  """`config.num_envs` environments of the run's task (or made by `make_environment(index)`)."""
  factory = make_environment or functools.partial(
      environments.make_environment, config.domain, config.task, dict(config.task_kwargs),
      config.seed)
  return vector_env.BatchedEnvironment(factory, config.num_envs, config.num_workers, info=info)


def network_config(config, observation_spec, action_size, keys=None):
  """The NetworkConfig of a policy for the run's task: its observation keys, layers and noise."""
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


def stop_radius(config):
  """The goal radius at which a policy of the run's task stops on goto, or None.

  A policy trained on drawn headings walks along a unit command: on goto it is given the unit
  vector to the goal and must be told where to stop (`policies.StopAtGoal`).
  """
  facts = environments.task_facts(config.domain, config.task, config.task_kwargs)
  if facts.command == 'heading' and facts.fixed_heading is None:
    return environments.task_facts(config.domain, 'goto').goal_radius
  return None


def run_loop(config, run, environment, learner, make_agent, description, save_policy,
             progress=True, num_threads=1):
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
  """
  torch.set_num_threads(num_threads)
  counter = counting.Counter()
  state = run.restore(description)
  if state is not None:
    learner.restore(state['learner'])
    counter.restore(state['counter'])
  checkpointer = run.checkpointer(
      description, lambda: {'learner': learner.save(), 'counter': counter.save(),
                            'time': time.time()}, config.checkpoint_interval)
  start_steps = counter.get_counts().get('steps', 0)
  bar = loggers.ProgressBar(config.num_steps, start_steps) if progress else None
  episode_logger = run.logger(EPISODES_LOG, bar)
  learner_logger = run.logger('learner')
  started = time.time()

  def on_update(metrics):
    learner_logger.write(dict(metrics, steps=counter.get_counts().get('steps', 0),
                              wall_seconds=time.time() - started))
    if checkpointer.maybe_save():
      save_policy()

  loop = environment_loop.EnvironmentLoop(environment, make_agent(on_update), counter=counter,
                                          logger=episode_logger)
  try:
    remaining = config.num_steps - start_steps
    if remaining > 0:
      loop.run(num_steps=remaining)
  finally:
    checkpointer.maybe_save(force=True)
    save_policy()
    episode_logger.close()
    learner_logger.close()
  return run.policy_path


def on_policy_agent(learner, adder, action_spec):
  """`make_agent` for `run_loop`: a GaussianActor that steps `learner` when `adder` is full."""
  def make_agent(on_update):
    actor = actors.GaussianActor(copy.deepcopy(learner.policy), variable_source=learner,
                                 adder=adder, action_spec=action_spec)
    return agent_lib.Agent(actor, learner, adder, on_update=on_update)
  return make_agent


def train_on_policy(config, run, learner_config, make_learner, progress=True,
                    make_environment=None, info=environments.command_velocity, save_policy=None,
                    keys=None, act_every=None):
  """Trains one policy with an on-policy learner; returns the policy file's path.

  Args:
    config, run: The TrainConfig and RunDirectory.
    learner_config: The learner's config, with the run's overrides applied.
    make_learner: `(network_config, learner_config, control_steps_per_step) -> (learner,
      adder)`.
    make_environment, info: The environments (default: the run's task) and their info.
    save_policy: `(path, policy, metadata) -> None`; default: a Gaussian policy file.
    keys: The policy's observation keys (default: the task's, `environments.observation_keys`).
    act_every: Control steps each action is held for, when it is more than one (a selector).
  """
  environment = batched_environment(config, make_environment, info)
  try:
    action_size = environment.action_spec().shape[0]
    network = network_config(config, environment.observation_spec(), action_size, keys)
    learner, adder = make_learner(network, learner_config, act_every or 1)
    description = {'task': config.task, 'domain': config.domain, 'agent': config.agent,
                   'network': network.to_dict(), 'act_every': act_every,
                   'learner': dataclasses.asdict(learner_config)}
    metadata = policy_metadata(config, run)
    if save_policy is None:
      radius = stop_radius(config)
      save_policy = functools.partial(policies.save_policy, stop_at_goal=radius)
    return run_loop(config, run, environment, learner,
                    on_policy_agent(learner, adder, environment.action_spec()), description,
                    lambda: save_policy(run.policy_path, learner.policy, metadata), progress)
  finally:
    environment.close()
