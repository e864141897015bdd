"""agents/agent.py: the Agent, and the OverlappingAgent that learns while it acts."""

import threading

import numpy as np
import pytest
import torch

from agents import actors
from agents import adders
from agents import agent as agent_lib
from agents import environment_loop
from agents import networks
from agents import policies
from agents.envs import vector_env
from agents.learners import ppo
from tests import fake_envs


def _reach(make_agent, num_steps=20_000, seed=0):
  """Trains PPO on the reach task with the agent `make_agent` builds; returns the learner, the
  metrics of every update and the mean return of its deterministic policy."""
  torch.manual_seed(seed)
  config = ppo.PPOConfig(rollout_length=32, num_epochs=4, num_minibatches=4,
                         learning_rate=1e-3, reward_scale=1.0, anneal_learning_rate=False)
  network = networks.NetworkConfig(obs_keys=('state',), obs_dim=2, action_dim=1,
                                   hidden=(32, 32))
  adder = adders.RolloutAdder(config.rollout_length)
  learner = ppo.PPOLearner(network, adder, config, seed=seed)
  # The overlapping actor draws from its own generator, as training.on_policy_agent gives it.
  generator = (torch.Generator().manual_seed(seed) if make_agent is agent_lib.OverlappingAgent
               else None)
  actor = actors.GaussianActor(networks.GaussianPolicy(network), learner, adder,
                               generator=generator)
  actor.update()
  logged = []
  agent = make_agent(actor, learner, adder, logged.append)
  env = vector_env.batched(fake_envs.make_reach, 8)
  environment_loop.EnvironmentLoop(env, agent).run(num_steps=num_steps)
  agent.finish()
  policy = policies.PolicyFunction(learner.policy, {})
  env, total = fake_envs.ReachEnv(seed=123), 0.0
  for _ in range(20):
    timestep = env.reset()
    while not timestep.last():
      timestep = env.step(policy(timestep))
      total += timestep.reward
  return learner, logged, total / 20


def test_the_overlapping_agent_learns_as_the_plain_one_does():
  _, plain_log, plain = _reach(agent_lib.Agent)
  learner, overlap_log, overlapped = _reach(agent_lib.OverlappingAgent)
  # A random policy scores about 9.5 of 20; moving to the target and staying about 19.
  assert plain > 17 and overlapped > 17, (plain, overlapped)
  # Every rollout is learned from, the last one included once finish() has waited for it.
  assert len(overlap_log) == len(plain_log) == learner.num_updates
  # One update's lag: its first minibatch already sees a policy that moved since it acted.
  assert overlap_log[1]['approx_kl'] > plain_log[1]['approx_kl']


def test_the_overlapping_agent_is_deterministic_whatever_the_threads_timing():
  first, _, _ = _reach(agent_lib.OverlappingAgent, num_steps=4_000)
  second, _, _ = _reach(agent_lib.OverlappingAgent, num_steps=4_000)
  for a, b in zip(first.policy.state_dict().values(), second.policy.state_dict().values()):
    torch.testing.assert_close(a, b, rtol=0, atol=0)


class _Recorder:
  """A learner and actor stand-in that records which weights acted and which updated."""

  def __init__(self, fail_on=None):
    self.weights, self.acted_with, self.updated_from = 0, [], []
    self.threads = []
    self._fail_on = fail_on

  def step(self, rollout):
    self.threads.append(threading.current_thread().name)
    self.updated_from.append((rollout['acted_with'], self.weights))
    if self.weights + 1 == self._fail_on:
      raise RuntimeError('the learner broke')
    self.weights += 1
    return {'update': self.weights}


class _Adder:
  def __init__(self, recorder, length=2):
    self._recorder, self._length, self._rows = recorder, length, []

  def add(self):
    self._rows.append(self._recorder.actor_weights)

  def is_full(self):
    return len(self._rows) >= self._length

  def rollout(self):
    assert len(set(self._rows)) == 1  # One rollout, one set of weights.
    return {'acted_with': self._rows[0]}

  def reset(self):
    self._rows = []


class _Actor:
  def __init__(self, recorder):
    self._recorder = recorder
    recorder.actor_weights = 0

  def update(self, wait=False):
    self._recorder.actor_weights = self._recorder.weights


def _drive(agent, adder, steps):
  for _ in range(steps):
    adder.add()
    agent.update()


def test_each_rollout_is_collected_one_update_behind_and_learned_in_order():
  recorder = _Recorder()
  adder = _Adder(recorder)
  logged = []
  agent = agent_lib.OverlappingAgent(_Actor(recorder), recorder, adder, logged.append)
  _drive(agent, adder, 8)
  agent.finish()
  # Rollouts 1 and 2 act with the first weights; rollout k+1 with those of update k-1.
  assert recorder.updated_from == [(0, 0), (0, 1), (1, 2), (2, 3)]
  assert logged == [{'update': 1}, {'update': 2}, {'update': 3}, {'update': 4}]
  assert all(name.startswith('learner') for name in recorder.threads)


def test_a_learner_error_reaches_the_caller():
  recorder = _Recorder(fail_on=2)
  adder = _Adder(recorder)
  agent = agent_lib.OverlappingAgent(_Actor(recorder), recorder, adder)
  with pytest.raises(RuntimeError, match='the learner broke'):
    _drive(agent, adder, 8)
  agent.finish()  # The error was already raised once; nothing is left in flight.


def test_finish_waits_for_the_update_in_flight_and_logs_it():
  recorder = _Recorder()
  adder = _Adder(recorder)
  logged = []
  agent = agent_lib.OverlappingAgent(_Actor(recorder), recorder, adder, logged.append)
  _drive(agent, adder, 2)  # One full rollout: its update starts and nothing waits for it.
  agent.finish()
  assert logged == [{'update': 1}] and recorder.actor_weights == 1
  np.testing.assert_equal(recorder.weights, 1)
