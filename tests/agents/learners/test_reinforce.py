"""agents/learners/reinforce.py: REINFORCE learns the reach task far beyond random."""

import copy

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
from agents.learners import on_policy
from agents.learners import reinforce
from tests import fake_envs
from tests.agents import helpers
from tests.agents.helpers import mean_return as _mean_return
from tests.agents.helpers import reach_network as _reach_network


def test_reinforce_learns_reach_far_beyond_random():
  torch.manual_seed(0)
  config = reinforce.ReinforceConfig(learning_rate=1e-2, batch_size=400)
  adder = adders.RolloutAdder(config.batch_size // 8)
  learner = reinforce.ReinforceLearner(_reach_network(), adder, config)
  actor = actors.GaussianActor(networks.GaussianPolicy(learner.network_config), learner, adder)
  actor.update()
  env = vector_env.batched(fake_envs.make_reach, 8)
  environment_loop.EnvironmentLoop(env, agent_lib.Agent(actor, learner, adder)).run(
      num_steps=10_000)
  assert learner.num_updates == 26
  # Random scores about 9.5 of 20; three seeds reached 17.6 to 18.5.
  assert _mean_return(policies.PolicyFunction(learner.policy, {})) > 15


def test_the_policy_gradient_loss_of_a_hand_worked_case():
  # Advantages 1, 2, 3 normalise to -1, 0, 1 (std 1): L = -mean(-1 * -1 + 0 + -3 * 1) = 2 / 3.
  loss = reinforce.policy_gradient_loss(torch.tensor([-1.0, -2.0, -3.0]),
                                        torch.tensor([1.0, 2.0, 3.0]))
  assert float(loss) == pytest.approx(2 / 3, rel=1e-6)
  # Raising the log-probability of the better action lowers the loss.
  better = reinforce.policy_gradient_loss(torch.tensor([-1.0, -2.0, -2.5]),
                                          torch.tensor([1.0, 2.0, 3.0]))
  assert float(better) < float(loss)


def test_the_advantages_are_normalised_by_their_spread():
  # Advantages 0 and 4: mean 2, std 2.83, so they normalise to -0.707 and +0.707.
  loss = reinforce.policy_gradient_loss(torch.tensor([-1.0, -3.0]), torch.tensor([0.0, 4.0]))
  a = 2 / np.sqrt(8)
  assert float(loss) == pytest.approx(-np.mean([-1.0 * -a, -3.0 * a]), rel=1e-6)


def test_one_update_is_the_policy_gradient_then_the_value_fit_written_out():
  config = reinforce.ReinforceConfig(learning_rate=1e-2, discount=0.8, value_epochs=2,
                                     value_minibatches=2, max_grad_norm=1.0)
  network = networks.NetworkConfig(obs_keys=('state',), obs_dim=3, action_dim=2, hidden=(8,))
  learner = reinforce.ReinforceLearner(network, adders.RolloutAdder(4), config, seed=2)
  rollout = helpers.random_rollout(obs_dim=3, action_dim=2)
  # The reference: Monte Carlo returns (lambda 1) at the config's discount, from copies.
  policy, value = copy.deepcopy(learner.policy), copy.deepcopy(learner.value)
  optimizer = torch.optim.Adam(list(policy.parameters()) + list(value.parameters()), lr=1e-2,
                               eps=1e-5)
  obs = torch.from_numpy(rollout['observation'])
  with torch.no_grad():
    values = value(obs)
    next_values = torch.cat([values[1:], value(torch.from_numpy(
        rollout['bootstrap_observation']['state']))[None]])
  advantage = on_policy.generalized_advantages(
      torch.from_numpy(rollout['reward']), values, next_values, torch.ones(4, 2),
      torch.zeros(4, 2), 0.8, 1.0).reshape(-1)
  returns, obs = advantage + values.reshape(-1), obs.reshape(8, 3)
  policy.train()
  log_prob = policy.distribution(obs).log_prob(
      torch.from_numpy(rollout['action']).reshape(8, 2)).sum(axis=1)
  normalised = (advantage - advantage.mean()) / advantage.std()
  policy_loss = -(log_prob * normalised).mean()
  optimizer.zero_grad()
  policy_loss.backward()
  norm = torch.nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
  optimizer.step()
  torch.manual_seed(4)
  for _ in range(2):
    for index in torch.randperm(8).tensor_split(2):
      value_loss = 0.5 * ((value(obs[index]) - returns[index]) ** 2).mean()
      optimizer.zero_grad()
      value_loss.backward()
      torch.nn.utils.clip_grad_norm_(value.parameters(), 1.0)
      optimizer.step()
  torch.manual_seed(4)
  metrics = learner.step(rollout)
  assert metrics['policy_loss'] == pytest.approx(policy_loss.item(), rel=1e-5)
  assert metrics['value_loss'] == pytest.approx(value_loss.item(), rel=1e-5)
  assert metrics['policy_grad_norm'] == pytest.approx(float(norm), rel=1e-5)
  assert metrics['batch_size'] == 8
  for ours, theirs in ((learner.policy, policy), (learner.value, value)):
    for (name, a), b in zip(ours.named_parameters(), theirs.parameters()):
      torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6, msg=name)


def test_the_policy_is_built_by_make_policy():
  network = networks.NetworkConfig(obs_keys=('state',), obs_dim=3, action_dim=2, hidden=(8,))
  built = networks.GaussianPolicy(network)
  learner = reinforce.ReinforceLearner(network, adders.RolloutAdder(4),
                                       make_policy=lambda config: built)
  assert learner.policy is built


def test_the_seed_draws_the_networks_0_by_default():
  network = networks.NetworkConfig(obs_keys=('state',), obs_dim=3, action_dim=2, hidden=(8,))
  weights = lambda learner: torch.cat([p.detach().reshape(-1) for p in learner.policy.parameters()])
  build = lambda **seed: reinforce.ReinforceLearner(network, adders.RolloutAdder(4), **seed)
  assert torch.equal(weights(build()), weights(build(seed=0)))
  assert not torch.equal(weights(build(seed=0)), weights(build(seed=3)))


def test_no_value_epochs_fit_no_value():
  network = networks.NetworkConfig(obs_keys=('state',), obs_dim=2, action_dim=1, hidden=(8,))
  learner = reinforce.ReinforceLearner(network, adders.RolloutAdder(4),
                                       reinforce.ReinforceConfig(value_epochs=0))
  rollout = helpers.random_rollout(obs_dim=2, action_dim=1)
  assert learner.step(rollout)['value_loss'] == 0.0
