"""Planner labels that are a function of what the network sees: policy-seeded planning.

The planner's own plans (`Planner.plan`) carry a nominal from step to step, so the action it
takes in a state depends on the plan in progress and on the noise that won, neither of which the
state shows: a network fitted to them explained 8-32 % of their variance
(`benchmarks/label_predictability.py`). Here, as in BMPC (Wang et al., ICLR 2025), every label is
planned afresh from the state, seeded by the network being trained:

  1. roll the network out in closed loop from the state, over the planner's horizon;
  2. add smooth noise to that control sequence (`Planner.improve`), roll the samples out, and
     average them weighted by exp(-cost / temperature) (MPPI);
  3. the label is the average's first control.

So a label is a function of (state, network, noise drawn from the label's own seed), and where
no sample beats the network it stays near the network's action: what is left to fit is the
planner's improvement. The episodes follow the labels (the planner acts), with sudden goal jumps
(Mordatch et al. 2015's task changes), so the data holds the turns and stops that goto needs.

A `Collector` holds an environment, a planner and a copy of the network, and turns a list of
episode numbers into (inputs, labels). Every episode and every label draws from its own seed,
so the same episodes give the same labels on one process or spread over Ray actors
(`RayCollectors`).
"""

import dataclasses
import time

import numpy as np
import torch

from agents import networks
from agents import policies
from agents.envs import observations
from agents.envs import ray_env
from agents.planning import planner as planner_lib
import locogen_suite


@dataclasses.dataclass
class LabelConfig:
  """How labels are planned and episodes run. The defaults were measured (distill_seeded.py)."""
  num_samples: int = 64  # Rollouts per label, the network's own included.
  noise: float = 0.3  # Std of the knot noise added to the network's controls.
  temperature: float = 0.3  # MPPI's, in cost units; larger averages more samples.
  horizon: float = 0.8
  iterations: int = 1  # Sample-and-average rounds per label.
  episode_steps: int = 300  # Control steps per labelled episode (15 s, goto's limit).
  jump_every: float = 5.0  # Mean seconds between goal jumps (0: none).
  jump_distance: tuple = (1.0, 8.0)  # Metres from the ant that a jumped goal lands.
  stop_chance: float = 0.2  # The share of jumps that put the goal where the ant is: stop there.

  def validate(self):
    planner_lib.make_config(method='mppi', num_samples=self.num_samples, noise=self.noise,
                            temperature=self.temperature, horizon=self.horizon,
                            iterations=self.iterations)
    if self.episode_steps < 1 or self.jump_every < 0 or not 0 <= self.stop_chance <= 1:
      raise ValueError('episode_steps must be positive, jump_every non-negative and stop_chance '
                       'in [0, 1].')
    low, high = self.jump_distance
    if not 0 <= low <= high:
      raise ValueError(f'jump_distance must be (low, high) with 0 <= low <= high, got '
                       f'{self.jump_distance!r}.')


class SeededPlanner:
  """`expert(time_step) -> action`: every step, the planner's improvement of `proposal`'s plan
  from the environment's state (`Planner.improve`), its noise drawn from the seed
  [*seed, step], so that a label is a function of the state, the proposal and the seed."""

  def __init__(self, env, proposal, config, seed, nthread=2):
    self._env, self._seed, self._step = env, tuple(np.atleast_1d(seed)), 0
    self._has_goal = getattr(env.task, 'COMMAND', None) == 'goal'
    self.planner = planner_lib.Planner(
        env.physics, env.task, env.control_timestep(), planner_lib.make_config(
            method='mppi', num_samples=config.num_samples, noise=config.noise,
            temperature=config.temperature, horizon=config.horizon,
            iterations=config.iterations, nthread=nthread),
        proposal=proposal)
    self.seconds = 0.0

  def __call__(self, time_step):
    del time_step  # The plan starts from the environment's physics, which holds it all.
    start = time.perf_counter()
    physics = self._env.physics
    goal = physics.goal_position() if self._has_goal else None
    rng = np.random.default_rng([*self._seed, self._step])
    action = self.planner.improve(physics, goal, rng)[0]
    self._step += 1
    self.seconds += time.perf_counter() - start
    return action

  @property
  def real_time_factor(self):
    return self._step * self.planner.control_timestep / max(self.seconds, 1e-9)

  def close(self):
    self.planner.close()


class Collector:
  """An environment, a planner and a copy of the network: episode numbers -> labelled states.

  The network runs on goto through `policies.GoalVelocity(radius, slow_distance)`, and its inputs
  are recorded as that wrapper hands them to it.
  """

  def __init__(self, network_config, label_config, seed, slow_distance, radius=0.0,
               domain='locogen_ant', nthread=2):
    torch.set_num_threads(1)  # The planner's rollout threads get the cores.
    self._config, self._seed, self._domain, self._nthread = label_config, seed, domain, nthread
    self._network = networks.GaussianPolicy(network_config).eval()
    self._student = policies.GoalVelocity(policies.PolicyFunction(self._network, {}), radius,
                                          slow_distance)
    self._keys = network_config.obs_keys

  def collect(self, state_dict, episode_numbers):
    """Labels the episodes `episode_numbers` with the network of `state_dict`.

    Returns a dict: inputs [N, obs_dim] and labels [N, nu] (float32), the network's own actions
    [N, nu], and the counts of steps, falls and goal jumps, and the planner's seconds.
    """
    self._network.load_state_dict(state_dict)
    return merge(self._episode(number) for number in episode_numbers)

  def _episode(self, number):
    config = self._config
    random = np.random.RandomState([self._seed, number])
    env = locogen_suite.load(self._domain, 'goto', task_kwargs={
        'random': np.random.RandomState([self._seed, number, 1]),
        'time_limit': float('inf')})  # The episode ends after episode_steps, or by a fall.
    expert = SeededPlanner(env, self._student.actions, config, (self._seed, number),
                           self._nthread)
    jump_chance = config.jump_every and env.control_timestep() / config.jump_every
    inputs, labels, actions = [], [], []
    falls = jumps = 0
    try:
      time_step = env.reset()
      for step in range(config.episode_steps):
        if step and random.uniform() < jump_chance:
          jumps += 1
          self._jump(env.physics, random)
          time_step = time_step._replace(observation=env.task.get_observation(env.physics))
        label = expert(time_step)
        inputs.append(observations.flatten(self._student.observation(time_step.observation),
                                           self._keys))
        labels.append(label)
        actions.append(self._student.actions(time_step.observation))
        time_step = env.step(label)
        if time_step.last():
          falls += bool(env.physics.has_fallen())
          break
    finally:
      expert.close()
      env.close()
    return {'inputs': np.asarray(inputs, np.float32), 'labels': np.asarray(labels, np.float32),
            'actions': np.asarray(actions, np.float32), 'steps': len(labels), 'falls': falls,
            'jumps': jumps, 'planner_seconds': expert.seconds}

  def _jump(self, physics, random):
    """Moves the goal: to where the ant is (stop there), or to a new point near it."""
    here = physics.torso_position()[:2]
    if random.uniform() < self._config.stop_chance:
      physics.set_goal_position(here)
    else:
      angle = random.uniform(-np.pi, np.pi)
      physics.set_goal_position(here + random.uniform(*self._config.jump_distance) *
                                np.array([np.cos(angle), np.sin(angle)]))


def merge(batches):
  """One batch of `Collector.collect`'s batches, in their order."""
  batches = list(batches)
  if not batches:
    raise ValueError('No episodes to label.')
  return {key: np.concatenate([b[key] for b in batches])
          for key in ('inputs', 'labels', 'actions')} | {
              key: sum(b[key] for b in batches)
              for key in ('steps', 'falls', 'jumps', 'planner_seconds')}


class LocalCollectors:
  """One Collector in this process, its planner on `nthread` rollout threads."""

  def __init__(self, *args, nthread=2, **kwargs):
    self._collector = Collector(*args, nthread=nthread, **kwargs)

  def collect(self, state_dict, episode_numbers):
    return self._collector.collect(state_dict, list(episode_numbers))

  def close(self):
    pass


class RayCollectors:
  """`num_actors` Collectors on Ray actors, one rollout thread each; episodes are dealt out
  round-robin and the batches put back in episode order, so the labels are those of one local
  Collector given the same episodes."""

  def __init__(self, *args, num_actors=None, address='', **kwargs):
    ray = ray_env.connect(address)
    count = num_actors or max(1, int(ray.cluster_resources().get('CPU', 1)))
    remote = ray.remote(num_cpus=1)(Collector)
    self._ray = ray
    self._actors = [remote.remote(*args, nthread=1, **kwargs) for _ in range(count)]

  def collect(self, state_dict, episode_numbers):
    numbers = list(episode_numbers)
    state = self._ray.put({k: v.detach().clone() for k, v in state_dict.items()})
    futures = {}
    for index, number in enumerate(numbers):
      actor = self._actors[index % len(self._actors)]
      futures[number] = actor.collect.remote(state, [number])
    return merge(self._ray.get([futures[number] for number in numbers]))

  def close(self):
    for actor in self._actors:
      self._ray.kill(actor)
    self._actors = []
