"""`distill`: the sampling planner distilled into a network, DAgger-style (Approach 1's expert).

  iteration 0:  the planner drives; every visited state is labelled with its action.
  iteration k:  each step, the planner's action is taken with probability beta^k, else the
                network's, so the network meets the states its own mistakes lead to; every
                visited state is labelled with the planner's action there.
  after each:   regress the network onto all the labels so far (DAgger's aggregate dataset),
                with the run's noise injection (--noise_obs, --noise_hidden) during the fit.

The network also sees the action taken at the previous step (`policies.PreviousAction` feeds it
back when the policy runs). Without it the network cannot tell where the planner is in its plan:
measured, a network of the observation alone learned the average of the planner's gaits and
stood still (0.01 m/s, no goal reached after 10k labels).

Labelling runs the planner on both cores (its rollouts are multi-threaded), one environment at
a time. The dataset is checkpointed with the network every --checkpoint_interval seconds and at
the end of each iteration, so a kill loses at most that much labelling, and --resume goes on.
After each iteration the network alone runs `eval_episodes` episodes: distill.csv holds success
and falls against labels and wall time, the curve the method is judged by.
"""

import dataclasses
import time

import numpy as np
import torch

from agents import episode
from agents import networks
from agents import policies
from agents.envs import environments
from agents.envs import observations
from agents.experiments import overrides
from agents.experiments import training
from agents.learners import regression
from agents.planning import planner as planner_lib
from agents.utils import loggers
import locogen_suite

NAME = 'distill'
HELP = 'the sampling planner distilled into a network (DAgger)'
TASKS = ('goto', 'walk')
PRESET = dict(hidden=(128, 128), activation='tanh')
CONTROLLERS = {'distill': 'goto_distill.pt'}
LOG = 'distill'


@dataclasses.dataclass
class DistillConfig:
  iterations: int = 8
  labels_per_iteration: int = 5000  # Control steps labelled by the planner per iteration.
  beta: float = 0.5  # The planner acts with probability beta^k in iteration k.
  # The labelling planner: every step planned afresh (a label is the plan's first action), with
  # half the samples of the planner's default to keep labels cheap.
  num_samples: int = 64
  horizon: float = 0.8
  # Feed the network its previous action (see the module docstring). Off, it sees the
  # observation alone, which the coupling below needs.
  previous_action: bool = True
  # lambda of the planner's coupling cost lambda * ||a - pi(s)||^2 to the network (Mordatch et
  # al.), from iteration 1 on; 0: the plain DAgger above.
  prior_cost: float = 0.0
  regression_epochs: int = 30
  regression_batch_size: int = 256
  regression_learning_rate: float = 1e-3
  eval_episodes: int = 10

  def validate(self):
    if self.iterations < 1 or self.labels_per_iteration < 1 or self.eval_episodes < 0:
      raise ValueError('iterations and labels_per_iteration must be positive, eval_episodes '
                       'non-negative.')
    if not 0 <= self.beta <= 1:
      raise ValueError(f'beta must be in [0, 1], got {self.beta!r}.')
    if self.prior_cost < 0:
      raise ValueError(f'prior_cost must be non-negative, got {self.prior_cost!r}.')
    if self.prior_cost and self.previous_action:
      raise ValueError('prior_cost needs previous_action=False: the planner scores the '
                       "network's actions on its rollouts' observations alone.")


def _run_student(policy, domain, task, episodes, seed):
  """Success and fall rates of `policy` alone over `episodes` seeded episodes."""
  env = locogen_suite.load(domain, task, task_kwargs={'random': seed})
  ending = episode.Ending()
  successes = falls = 0
  for _ in range(episodes):
    episode.run_episode(policy, env, [ending])
    falls += ending.terminated  # A divergence counts as a fall here.
    successes += bool(getattr(env.task, 'success', lambda physics: False)(env.physics))
  env.close()
  return successes / max(episodes, 1), falls / max(episodes, 1)


def train(config, run, progress=True):
  settings = overrides.settings(config, DistillConfig())
  settings.validate()
  torch.set_num_threads(1)  # The planner's rollout threads get the cores.
  env = locogen_suite.load(config.domain, config.task,
                           task_kwargs=dict(config.task_kwargs, random=config.seed))
  facts = environments.task_facts(config.domain, config.task, config.task_kwargs)
  spec = dict(env.observation_spec())
  if settings.previous_action:
    spec[policies.PREVIOUS_ACTION] = env.action_spec()
  keys = environments.observation_keys(facts, spec)
  network = training.network_config(config, spec, env.action_spec().shape[0], keys)
  student = networks.GaussianPolicy(network).eval()
  acting = policies.PolicyFunction(student, {})

  def make_expert(iteration):
    coupled = settings.prior_cost if iteration else 0.0  # Iteration 0's network is untrained.
    return planner_lib.mpc_policy(env, num_samples=settings.num_samples,
                                  horizon=settings.horizon, replan_every=1,
                                  seed=config.seed + iteration, prior_cost=coupled,
                                  prior=acting.actions if coupled else None)
  # Like --num_steps elsewhere, `iterations` may grow on --resume: a run can be extended.
  description = {'task': config.task, 'domain': config.domain, 'agent': NAME,
                 'network': network.to_dict(),
                 'settings': dict(dataclasses.asdict(settings), iterations=None)}
  inputs, targets = [], []
  iteration = labels = 0
  wall = 0.0
  state = run.restore(description)
  if state is not None:
    student.load_state_dict(state['policy'])
    inputs, targets = [state['inputs'].numpy()], [state['targets'].numpy()]
    iteration, labels, wall = int(state['iteration']), int(state['labels']), state['wall_seconds']
  random = np.random.RandomState([config.seed, iteration, labels])
  metadata = dict(training.policy_metadata(config, run), training_log=run.file(LOG + '.csv'))
  radius = training.stop_radius(config)
  started = time.time() - wall

  def checkpoint_state():
    return {'policy': student.state_dict(), 'iteration': iteration, 'labels': labels,
            'counter': {'steps': labels}, 'updates': iteration,
            'wall_seconds': time.time() - started,
            'inputs': torch.from_numpy(np.concatenate(inputs or [np.zeros((0, network.obs_dim),
                                                                          np.float32)])),
            'targets': torch.from_numpy(np.concatenate(targets or [np.zeros(
                (0, network.action_dim), np.float32)]))}

  checkpointer = run.checkpointer(description, checkpoint_state, config.checkpoint_interval)
  total = settings.iterations * settings.labels_per_iteration
  bar = loggers.ProgressBar(total, labels) if progress else None
  log = run.logger(LOG)
  zero = np.zeros(network.action_dim)
  expert = None
  try:
    while iteration < settings.iterations:
      beta = settings.beta ** iteration
      if expert is not None:
        expert.close()
      expert = make_expert(iteration)
      timestep, previous = env.reset(), zero
      while labels < (iteration + 1) * settings.labels_per_iteration:
        if timestep.last():
          timestep, previous = env.reset(), zero
        label = expert(timestep)
        observation = dict(timestep.observation)
        if settings.previous_action:
          observation[policies.PREVIOUS_ACTION] = previous
        inputs.append(observations.flatten(observation, keys)[None])
        targets.append(label.astype(np.float32)[None])
        previous = label if random.uniform() < beta else acting.actions(observation)
        timestep = env.step(previous)
        labels += 1
        if bar is not None and labels % 100 == 0:
          bar.write({'steps': labels})
        checkpointer.maybe_save()
      data_in, data_out = np.concatenate(inputs), np.concatenate(targets)
      inputs, targets = [data_in], [data_out]
      loss = regression.regress(student, data_in, data_out, settings.regression_epochs,
                                settings.regression_batch_size,
                                settings.regression_learning_rate, seed=config.seed + iteration)
      iteration += 1
      alone = acting if radius is None else policies.StopAtGoal(acting, radius)
      if settings.previous_action:
        alone = policies.PreviousAction(alone, network.action_dim)
      success, falls = _run_student(alone, config.domain, 'goto', settings.eval_episodes,
                                    seed=config.seed + 1000)
      row = {'iteration': iteration, 'beta': beta, 'labels': labels,
             'wall_seconds': time.time() - started, 'regression_loss': loss,
             'goto_success': success, 'goto_falls': falls,
             'planner_real_time_factor': expert.real_time_factor}
      log.write(dict(row, steps=labels))
      if progress:
        print('\n' + ', '.join(f'{k} {v:.3g}' for k, v in row.items()), flush=True)
      checkpointer.maybe_save(force=True)
      policies.save_policy(run.policy_path, student, metadata, stop_at_goal=radius)
  finally:
    checkpointer.maybe_save(force=True)
    policies.save_policy(run.policy_path, student, metadata, stop_at_goal=radius)
    log.close()
    if expert is not None:
      expert.close()
    env.close()
    if bar is not None:
      bar.close()
  return run.policy_path
