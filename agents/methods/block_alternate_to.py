"""`block_alternate_to`: Algorithm 1 of the study, block-alternate training with a trajectory
optimiser as each primitive's expert.

  cycle 0:    for each primitive task i, the sampling planner walks along i's heading; every
              visited state is labelled with its action a_i. Regress pi(s, command) onto them.
  cycle k>0:  the same, but the planner's cost adds lambda * ||a - pi(s)||^2 (`prior_cost`,
              Mordatch et al.'s coupling), and pi's own closed-loop rollout is one of its
              samples (`propose`): each expert now plans near what pi does, so the experts agree
              with each other and pi can fit them all. Regress pi onto every label so far
              (DAgger's aggregate).

The planner replaces Algorithm 1's per-task policies pi_i: its plans are the trajectory
optimisation, and its actions the targets. With `student_probability`, pi itself takes that
share of the steps, so the labels also cover the states its own mistakes lead to.

pi sees the torso's tilt but not its yaw (`yaw_invariant`): the four headings then teach it one
skill, walking along the egocentric command, rather than four, so that it can interpolate.

With `labels='seeded'` (the recipe 'seeded'), each expert is instead the planner seeded by pi
(agents/planning/labels.py): every label is planned afresh from the state, as MPPI's improvement of
pi's own closed-loop plan along the primitive's heading, so it is a function of the state and pi
rather than of a plan in progress; the coupling is then in the seeding, and `prior_cost` is not
used. pi may start from a walker (--init_policy); its observation normaliser is then kept.

After each cycle pi runs alone, on the eight compass headings (the four primitives' and the four
between them) and on goto through `policies.StopAtGoal`. block_alternate_to.csv holds regression
loss, speed and heading error at and between the primitive headings, and goto success, against
labels and wall time. A checkpoint (the network, every label, the random state) is written after
each primitive's labelling, so a kill loses at most one phase, and --resume goes on from there.
"""

import dataclasses
import math
import os

import numpy as np
import torch

from agents import episode
from agents import networks
from agents import policies
from agents.envs import environments
from agents.envs import observations
from agents.experiments import overrides
from agents.experiments import phased
from agents.learners import regression
from agents.planning import labels as labels_lib
from agents.planning import planner as planner_lib
from agents.policies import primitives
import locogen_suite

NAME = 'block_alternate_to'
HELP = 'Algorithm 1 of the study: block-alternate training with the planner as each expert'
TASKS = ('goto', 'walk')
PRESET = {}
CONTROLLERS = {'block_alternate_to': 'goto_block_alternate_to.pt'}
LOG = 'block_alternate_to'
FINE_TUNES = True
LABELS = ('warm', 'seeded')
_PRETRAINED = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                           'pretrained')
# Seeded labels from the pretrained takeover walker (which sees the command and the torso's
# tilt, as pi does): the labels' measured settings (agents/planning/labels.py), a fine-tuning's
# step size, and three cycles.
RECIPES = {'seeded': {'init_policy': os.path.join(_PRETRAINED, 'walk_takeover.pt'),
                      'learner': dict(labels='seeded', noise=0.3, temperature=0.3,
                                      prior_cost=0.0, num_cycles=3, regression_epochs=10,
                                      regression_learning_rate=3e-4)}}
# The primitives' four headings and the four between them (compare.py's compass).
_EVAL_HEADINGS = tuple(np.radians(np.arange(0, 360, 45)))
_FIT_COLUMNS = ('regression_loss', 'heading_falls', 'speed_at', 'error_deg_at', 'speed_between',
                'error_deg_between', 'goto_success', 'goto_falls')


@dataclasses.dataclass
class BlockAlternateTOConfig:
  num_cycles: int = 6
  labels_per_task: int = 1500  # Control steps the planner labels per primitive per cycle.
  prior_cost: float = 0.1  # lambda; cycle 0 uses none, since pi is untrained.
  student_probability: float = 0.0  # The share of steps pi takes instead of the planner.
  # From cycle 1, pi's own closed-loop rollout is one of the planner's samples, so a plan is
  # never worse than what pi would do, and where pi already does well, the label is its action.
  propose: bool = True
  # pi sees the torso's tilt (`observations.torso_gravity`) instead of its whole orientation, so
  # it cannot tell the world headings apart: all it can learn is to walk along the egocentric
  # command, the same way along every heading. The planner is yaw-equivariant (the physics and
  # the rewards are), so its labels along the four headings agree on that.
  yaw_invariant: bool = True
  # The labelling planner: replans every step (a label is the plan's first action).
  num_samples: int = 64
  horizon: float = 0.8
  noise: float = 0.6
  planner_method: str = 'sampling'
  temperature: float = 0.02
  # 'warm': the planner's own plans (warm-started from the last); 'seeded': planned afresh from
  # each state around pi's plan (see the module docstring).
  labels: str = 'warm'
  regression_epochs: int = 30
  regression_batch_size: int = 256
  regression_learning_rate: float = 1e-3
  general_hidden: tuple = (128, 128)  # Without --init_policy.
  eval_seconds: float = 5.0  # Per heading.
  eval_goto_episodes: int = 10

  def validate(self):
    if self.num_cycles < 1 or self.labels_per_task < 1:
      raise ValueError('num_cycles and labels_per_task must be positive.')
    if self.prior_cost < 0:
      raise ValueError(f'prior_cost must be non-negative, got {self.prior_cost!r}.')
    if not 0 <= self.student_probability <= 1:
      raise ValueError('student_probability must be in [0, 1], got '
                       f'{self.student_probability!r}.')
    if self.labels not in LABELS:
      raise ValueError(f'labels must be one of {LABELS}, got {self.labels!r}.')
    if self.eval_seconds <= 0 or self.eval_goto_episodes < 0:
      raise ValueError('eval_seconds must be positive and eval_goto_episodes non-negative.')


def _drive(policy, env):
  """One episode of `policy` in `env`: (mean speed along the task's command, whether it ended
  by a fall or a divergence, the torso's start and end positions)."""
  ending = episode.Ending()
  metrics = episode.run_episode(policy, env, [episode.CommandVelocity(), ending, episode.Path()])
  return metrics['speed'], ending.terminated, metrics['path'][0], metrics['path'][-1]


def heading_metrics(policy, domain, seconds, seed):
  """pi alone along the compass headings: speed and error at and between the primitives'."""
  own = [math.atan2(math.sin(h), math.cos(h)) for h in locogen_suite.HEADINGS.values()]
  rows = {'at': [], 'between': []}
  falls = 0
  for heading in _EVAL_HEADINGS:
    env = locogen_suite.load(domain, 'walk', task_kwargs={
        'heading': float(heading), 'time_limit': seconds, 'random': seed})
    speed, fell, start, end = _drive(policy, env)
    env.close()
    falls += fell
    at = min(abs(math.remainder(heading - o, 2 * math.pi)) for o in own) < 1e-6
    # The error of the mean velocity's direction, start to end, as compare.py measures it.
    (dx, dy) = end - start
    error = abs(math.remainder(math.atan2(dy, dx) - heading, 2 * math.pi))
    rows['at' if at else 'between'].append((speed, math.degrees(error)))
  metrics = {'heading_falls': falls / len(_EVAL_HEADINGS)}
  for where, values in rows.items():
    metrics[f'speed_{where}'] = float(np.mean([v[0] for v in values]))
    metrics[f'error_deg_{where}'] = float(np.mean([v[1] for v in values]))
  return metrics


def goto_metrics(policy, domain, episodes, seed):
  if not episodes:
    return {}
  env = locogen_suite.load(domain, 'goto', task_kwargs={'random': seed})
  successes = falls = 0
  for _ in range(episodes):
    _, fell, _, _ = _drive(policy, env)
    falls += fell
    successes += bool(env.task.success(env.physics))
  env.close()
  return {'goto_success': successes / episodes, 'goto_falls': falls / episodes}


class Learner(phased.Learner):
  """pi and every label so far; a phase is one primitive's labelling by the planner, and the
  cycle's last phase ends with pi's regression onto every label and pi's evaluation alone."""
  LOG = LOG

  def __init__(self, config, run, resources):
    del resources  # Each phase opens and closes its own environment and planner.
    super().__init__(config, run)
    self.settings = settings = overrides.settings(config, BlockAlternateTOConfig())
    settings.validate()
    self.tasks = tasks = list(primitives.PRIMITIVE_TASKS)
    probe = locogen_suite.load(config.domain, tasks[0])
    spec, action_size = probe.observation_spec(), probe.action_spec().shape[0]
    probe.close()
    keys = tuple(spec)  # Proprioception and the command: the egocentric heading.
    if settings.yaw_invariant:
      keys = tuple('torso_gravity' if k == 'torso_orientation' else k for k in keys)
    self.keys = keys
    self.general = networks.GaussianPolicy(networks.NetworkConfig(
        obs_keys=keys, obs_dim=networks.observation_size(spec, keys), action_dim=action_size,
        hidden=tuple(settings.general_hidden), activation='tanh')).eval()
    self.start = None
    if config.init_policy:
      self.start = _start_network(config.init_policy, keys)
      self.general = networks.GaussianPolicy(self.start.config).eval()
      self.general.load_state_dict(self.start.state_dict())
    self.acting = policies.PolicyFunction(self.general, {})
    self.phases = [(cycle, task) for cycle in range(settings.num_cycles) for task in tasks]
    self.num_phases = len(self.phases)
    self.description = {
        'agent': NAME, 'domain': config.domain, 'tasks': tasks,
        'init_policy': policies.sha256(config.init_policy) if self.start else None,
        'settings': {k: list(v) if isinstance(v, tuple) else v
                     for k, v in dataclasses.asdict(settings).items()}}
    self.metadata['primitives'] = tasks
    self.data = {task: ([], []) for task in tasks}
    self.phases_done, self.labels = 0, 0
    self.radius = environments.task_facts(config.domain, 'goto').goal_radius

  def restore(self, state):
    self.general.load_state_dict(state['general'])
    self.phases_done, self.labels = int(state['phases_done']), int(state['labels'])
    self.data.update({task: ([x.numpy()], [y.numpy()]) for task, (x, y) in state['data'].items()})
    return self.phases_done

  def save(self):
    stacked = {task: tuple(torch.from_numpy(np.concatenate(part)) for part in self.data[task])
               for task in self.tasks if self.data[task][0]}
    return {'general': self.general.state_dict(), 'phases_done': self.phases_done,
            'labels': self.labels, 'counter': {'steps': self.labels},
            'updates': self.phases_done, 'data': stacked}

  def progress(self):
    return self.labels, self.num_phases * self.settings.labels_per_task

  def step(self, index, bar, checkpoint):
    del checkpoint  # A phase resumes from its start.
    settings, config, data = self.settings, self.config, self.data
    cycle, task = self.phases[index]
    prior_cost = settings.prior_cost if cycle else 0.0
    # Every phase seeds its own episodes and choices, so a resumed run is the uninterrupted
    # one: nothing random outlives a phase.
    random = np.random.RandomState([config.seed, index])
    env = locogen_suite.load(config.domain, task, task_kwargs={'random': random})
    if settings.labels == 'seeded':
      prior_cost = 0.0
      expert = labels_lib.SeededPlanner(env, self.acting.actions, labels_lib.LabelConfig(
          num_samples=settings.num_samples, noise=settings.noise,
          temperature=settings.temperature, horizon=settings.horizon), (config.seed, index),
                                        nthread=config.num_workers)
    else:
      expert = planner_lib.mpc_policy(
          env, num_samples=settings.num_samples, horizon=settings.horizon,
          noise=settings.noise, method=settings.planner_method,
          temperature=settings.temperature, replan_every=1, prior_cost=prior_cost,
          prior=self.acting.actions if prior_cost else None, seed=config.seed + index,
          proposal=self.acting.actions if cycle and settings.propose else None)
    costs = []
    try:
      inputs, targets = _label(env, expert, self.acting, self.keys, settings, random, costs, bar,
                               self.labels)
    finally:
      expert.close()
      env.close()
    self.labels += len(inputs)
    data[task][0].append(inputs)
    data[task][1].append(targets)
    # Every row has every column (a CSV's are its first row's): NaN until the cycle's fit.
    row = dict({'cycle': cycle, 'task': task, 'steps': self.labels, 'labels': self.labels,
                'prior_cost': prior_cost, 'planner_real_time_factor': expert.real_time_factor,
                'label_disagreement': float(np.mean(costs)),
                'wall_seconds': self.wall_seconds()}, **dict.fromkeys(_FIT_COLUMNS, math.nan))
    if task == self.tasks[-1]:  # The cycle's last primitive: fit pi to every label so far.
      row['regression_loss'] = regression.regress(
          self.general, np.concatenate([x for t in self.tasks for x in data[t][0]]),
          np.concatenate([y for t in self.tasks for y in data[t][1]]),
          settings.regression_epochs, settings.regression_batch_size,
          settings.regression_learning_rate, seed=config.seed + cycle,
          update_normalizer=self.start is None, clipped=self.start is not None)
      alone = policies.PolicyFunction(self.general, {})
      row.update(heading_metrics(alone, config.domain, settings.eval_seconds,
                                 config.seed + 1000))
      row.update(goto_metrics(policies.StopAtGoal(alone, self.radius), config.domain,
                              settings.eval_goto_episodes, config.seed + 1000))
      row['wall_seconds'] = self.wall_seconds()
    self.phases_done = index + 1
    return row

  def save_policy(self, path):
    # pi learned walk-along-command; on goto it must be told where to stop.
    policies.save_policy(path, self.general, self.metadata, stop_at_goal=self.radius)


def _start_network(path, keys):
  """The network of the policy file at `path`, which must read pi's observations."""
  network = policies.network_of(policies.load_policy(path))
  if not isinstance(network, networks.GaussianPolicy) or network.config.obs_keys != keys:
    raise ValueError(f'--init_policy {path} must hold one network of the observations {keys}, '
                     'such as agents/pretrained/walk_takeover.pt.')
  return network


def _label(env, expert, student, keys, settings, random, disagreement, bar, labels):
  """`labels_per_task` steps of `env` labelled by `expert`; returns (pi's inputs, targets).

  The planner acts, or pi with `student_probability`. `disagreement` collects
  ||a_planner - a_pi||^2 per step, the coupling's measure of how far the experts are from pi.
  """
  inputs, targets = [], []
  timestep = env.reset()
  for step in range(settings.labels_per_task):
    if timestep.last():
      timestep = env.reset()
    label = expert(timestep)
    own = student.actions(timestep.observation)
    inputs.append(observations.flatten(timestep.observation, keys))
    targets.append(label.astype(np.float32))
    disagreement.append(float(np.square(label - own).sum()))
    take_own = random.uniform() < settings.student_probability
    timestep = env.step(own if take_own else label)
    if bar is not None and (step + 1) % 100 == 0:
      bar.write({'steps': labels + step + 1})
  return np.stack(inputs), np.stack(targets)
