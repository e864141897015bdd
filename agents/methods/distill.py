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

import numpy as np
import torch

from agents import episode
from agents import networks
from agents import policies
from agents.envs import environments
from agents.envs import observations
from agents.experiments import overrides
from agents.experiments import phased
from agents.experiments import training
from agents.learners import regression
from agents.planning import planner as planner_lib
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


class Learner(phased.Learner):
  """The network and every label so far; a phase is one DAgger iteration: label, regress, and
  run the network alone."""
  LOG = LOG
  mid_phase = True  # Its labels are kept as they come: a kill loses checkpoint_interval s at most.

  def __init__(self, config, run, resources):
    super().__init__(config, run)
    self.settings = settings = overrides.settings(config, DistillConfig())
    settings.validate()
    self.env = locogen_suite.load(config.domain, config.task,
                                  task_kwargs=dict(config.task_kwargs, random=config.seed))
    resources.callback(self.env.close)
    facts = environments.task_facts(config.domain, config.task, config.task_kwargs)
    spec = dict(self.env.observation_spec())
    if settings.previous_action:
      spec[policies.PREVIOUS_ACTION] = self.env.action_spec()
    self.keys = environments.observation_keys(facts, spec)
    self.network = training.network_config(config, spec, self.env.action_spec().shape[0],
                                           self.keys)
    self.student = networks.GaussianPolicy(self.network).eval()
    self.acting = policies.PolicyFunction(self.student, {})
    # Like --num_steps elsewhere, `iterations` may grow on --resume: a run can be extended.
    self.description = {'task': config.task, 'domain': config.domain, 'agent': NAME,
                        'network': self.network.to_dict(),
                        'settings': dict(dataclasses.asdict(settings), iterations=None)}
    self.num_phases = settings.iterations
    self.inputs, self.targets = [], []
    self.iteration = self.labels = 0
    self.random = np.random.RandomState([config.seed, 0, 0])
    self.radius = training.stop_radius(config)

  def restore(self, state):
    self.student.load_state_dict(state['policy'])
    self.inputs, self.targets = [state['inputs'].numpy()], [state['targets'].numpy()]
    self.iteration, self.labels = int(state['iteration']), int(state['labels'])
    # Mid-iteration, the planner's choices go on from a stream of their own.
    self.random = np.random.RandomState([self.config.seed, self.iteration, self.labels])
    return self.iteration

  def save(self):
    network = self.network
    return {'policy': self.student.state_dict(), 'iteration': self.iteration,
            'labels': self.labels, 'counter': {'steps': self.labels}, 'updates': self.iteration,
            'inputs': torch.from_numpy(np.concatenate(
                self.inputs or [np.zeros((0, network.obs_dim), np.float32)])),
            'targets': torch.from_numpy(np.concatenate(
                self.targets or [np.zeros((0, network.action_dim), np.float32)]))}

  def progress(self):
    return self.labels, self.settings.iterations * self.settings.labels_per_iteration

  def step(self, index, bar, checkpoint):
    settings, config = self.settings, self.config
    beta = settings.beta ** index
    coupled = settings.prior_cost if index else 0.0  # Iteration 0's network is untrained.
    expert = planner_lib.mpc_policy(self.env, num_samples=settings.num_samples,
                                    horizon=settings.horizon, replan_every=1,
                                    seed=config.seed + index, prior_cost=coupled,
                                    prior=self.acting.actions if coupled else None)
    try:
      zero = np.zeros(self.network.action_dim)
      timestep, previous = self.env.reset(), zero
      while self.labels < (index + 1) * settings.labels_per_iteration:
        if timestep.last():
          timestep, previous = self.env.reset(), zero
        label = expert(timestep)
        observation = dict(timestep.observation)
        if settings.previous_action:
          observation[policies.PREVIOUS_ACTION] = previous
        self.inputs.append(observations.flatten(observation, self.keys)[None])
        self.targets.append(label.astype(np.float32)[None])
        previous = label if self.random.uniform() < beta else self.acting.actions(observation)
        timestep = self.env.step(previous)
        self.labels += 1
        if bar is not None and self.labels % 100 == 0:
          bar.write({'steps': self.labels})
        checkpoint()
      data_in, data_out = np.concatenate(self.inputs), np.concatenate(self.targets)
      self.inputs, self.targets = [data_in], [data_out]
      loss = regression.regress(self.student, data_in, data_out, settings.regression_epochs,
                                settings.regression_batch_size,
                                settings.regression_learning_rate, seed=config.seed + index)
      self.iteration = index + 1
      alone = self.acting if self.radius is None else policies.StopAtGoal(self.acting,
                                                                          self.radius)
      if settings.previous_action:
        alone = policies.PreviousAction(alone, self.network.action_dim)
      success, falls = _run_student(alone, config.domain, 'goto', settings.eval_episodes,
                                    seed=config.seed + 1000)
      return {'iteration': self.iteration, 'beta': beta, 'labels': self.labels,
              'wall_seconds': self.wall_seconds(), 'regression_loss': loss,
              'goto_success': success, 'goto_falls': falls,
              'planner_real_time_factor': expert.real_time_factor, 'steps': self.labels}
    finally:
      expert.close()

  def save_policy(self, path):
    policies.save_policy(path, self.student, self.metadata, stop_at_goal=self.radius)
