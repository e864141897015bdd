"""agents/learners/ppo.py: PPO learns the reach task, with a learning rate that follows the
policy's change (PPOConfig.target_kl)."""

import collections
import copy

import numpy as np
import pytest
import torch

from agents import actors
from agents import adders
from agents import agent as agent_lib
from agents import core
from agents import environment_loop
from agents import networks
from agents import policies
from agents.envs import vector_env
from agents.learners import ppo
from tests import fake_envs
from tests.agents import helpers
from tests.agents.helpers import mean_return as _mean_return
from tests.agents.helpers import reach_network as _reach_network


def _reach_learner(**overrides):
  config = ppo.PPOConfig(**dict(dict(rollout_length=32, num_epochs=4, num_minibatches=4,
                                     learning_rate=1e-3, reward_scale=1.0), **overrides))
  network = networks.NetworkConfig(obs_keys=('state',), obs_dim=2, action_dim=1,
                                   hidden=(16, 16))
  adder = adders.RolloutAdder(config.rollout_length)
  return ppo.PPOLearner(network, adder, config), adder


def _learning_rate(learner):
  return learner.optimizer.param_groups[0]['lr']


@pytest.mark.parametrize('approx_kl, factor', [(0.05, 1 / 1.5), (0.021, 1 / 1.5),
                                               (0.0049, 1.5), (0.0, 1.5), (0.01, 1.0),
                                               (0.02, 1.0), (0.005, 1.0)])
def test_the_step_size_moves_by_1_5_outside_half_to_twice_the_target(approx_kl, factor):
  learner, _ = _reach_learner(target_kl=0.01)
  before = _learning_rate(learner)
  learner._adapt_learning_rate(approx_kl)
  assert _learning_rate(learner) == pytest.approx(before * factor, rel=1e-12)


def test_the_step_size_stays_within_its_bounds():
  learner, _ = _reach_learner(target_kl=0.01)
  for _ in range(100):
    learner._adapt_learning_rate(1.0)
  assert _learning_rate(learner) == pytest.approx(1e-5)
  for _ in range(100):
    learner._adapt_learning_rate(0.0)
  assert _learning_rate(learner) == pytest.approx(1e-2)


def test_a_negative_target_is_refused():
  with pytest.raises(ValueError, match='target_kl'):
    _reach_learner(target_kl=-0.01)


@pytest.mark.parametrize('target_kl', [0.003, 0.03])
def test_training_holds_the_measured_kl_near_the_target_and_logs_the_rate(target_kl):
  torch.manual_seed(0)
  learner, adder = _reach_learner(target_kl=target_kl)
  actor = actors.GaussianActor(networks.GaussianPolicy(learner.network_config), learner, adder)
  actor.update()
  logged = []
  agent = agent_lib.Agent(actor, learner, adder, on_update=logged.append)
  env = vector_env.batched(fake_envs.make_reach, 8)
  environment_loop.EnvironmentLoop(env, agent).run(num_steps=8_000)
  kls = [m['approx_kl'] for m in logged[5:]]
  # A schedule (the default) would leave the KL wherever the loss takes it; the rule keeps each
  # update's mean within a few times the target, for targets ten times apart.
  assert target_kl / 4 < np.median(kls) < 4 * target_kl, kls
  rates = [m['learning_rate'] for m in logged]
  assert rates[-1] == _learning_rate(learner)
  assert len(set(rates)) > 1


def _train_reach(num_steps=8_000, **overrides):
  torch.manual_seed(0)
  learner, adder = _reach_learner(**overrides)
  actor = actors.GaussianActor(networks.GaussianPolicy(learner.network_config), learner, adder)
  actor.update()
  logged = []
  agent = agent_lib.Agent(actor, learner, adder, on_update=logged.append)
  env = vector_env.batched(fake_envs.make_reach, 8)
  environment_loop.EnvironmentLoop(env, agent).run(num_steps=num_steps)
  return learner, logged


def test_the_exploration_std_stays_above_its_floor():
  free, _ = _train_reach()
  floored, logged = _train_reach(min_action_std=0.7)
  # The std starts at 0.61 and the reach task moves it no higher; the floor lifts it to 0.7.
  assert free.policy.log_std.exp().max() < 0.65
  assert floored.policy.log_std.exp().min() >= 0.7 * (1 - 1e-6)
  assert min(m['action_std'] for m in logged) >= 0.7 * (1 - 1e-6)


def test_a_negative_std_floor_is_refused():
  with pytest.raises(ValueError, match='min_action_std'):
    _reach_learner(min_action_std=-0.1)


def test_ppo_learns_reach_far_beyond_random():
  torch.manual_seed(0)
  # Its own generator: numpy's global one is in whatever state earlier tests left it.
  rng = np.random.default_rng(0)
  random_return = _mean_return(lambda ts: rng.uniform(-1, 1, 1))
  config = ppo.PPOConfig(rollout_length=32, num_epochs=4, num_minibatches=4,
                         learning_rate=1e-3, reward_scale=1.0, anneal_learning_rate=False)
  adder = adders.RolloutAdder(config.rollout_length)
  learner = ppo.PPOLearner(_reach_network(), adder, config)
  actor = actors.GaussianActor(networks.GaussianPolicy(learner.network_config), learner, adder)
  actor.update()

  class Agent(core.Actor):
    select_action, observe_first, observe = (actor.select_action, actor.observe_first,
                                             actor.observe)

    def update(self, wait=False):
      if adder.is_full():
        learner.step()
        actor.update()

  env = vector_env.batched(fake_envs.make_reach, 8)
  environment_loop.EnvironmentLoop(env, Agent()).run(num_steps=20_000)
  learned = policies.PolicyFunction(learner.policy, {})
  learned_return = _mean_return(learned)
  print(f'random {random_return:.2f} learned {learned_return:.2f}')
  # A random policy scores about 9.5 of 20; moving to the target and staying scores about 19.
  assert random_return < 11
  assert learned_return > 17, (random_return, learned_return)


def _state(module):
  return {k: v.clone() for k, v in module.state_dict().items()}


def test_the_value_warmup_fits_the_critic_and_leaves_the_policy_as_it_was():
  # 8,000 steps of 8 environments x 32 steps a rollout: 31 updates, the first 10 the critic's.
  learner, _ = _reach_learner(value_warmup_updates=10)
  start_policy, start_value = _state(learner.policy), _state(learner.value)
  torch.manual_seed(0)
  learner, adder = _reach_learner(value_warmup_updates=10)
  actor = actors.GaussianActor(networks.GaussianPolicy(learner.network_config), learner, adder)
  actor.update()
  logged, policies_seen = [], []

  def on_update(metrics):
    logged.append(metrics)
    policies_seen.append(_state(learner.policy))

  agent = agent_lib.Agent(actor, learner, adder, on_update=on_update)
  environment_loop.EnvironmentLoop(vector_env.batched(fake_envs.make_reach, 8), agent).run(
      num_steps=8_000)
  assert [m['value_warmup'] for m in logged[:11]] == [1.0] * 10 + [0.0]
  for state in policies_seen[:10]:  # Weights, log-std and observation statistics alike.
    for name, value in state.items():
      torch.testing.assert_close(value, start_policy[name], rtol=0, atol=0, msg=name)
  assert any(not torch.equal(policies_seen[-1][k], start_policy[k]) for k in start_policy)
  assert any(not torch.equal(v, start_value[k]) for k, v in _state(learner.value).items())
  # The critic learns in the warm-up: the first fit explains more of the returns than none.
  assert logged[9]['explained_variance'] > logged[0]['explained_variance']


def test_a_negative_value_warmup_is_refused():
  with pytest.raises(ValueError, match='value_warmup_updates'):
    _reach_learner(value_warmup_updates=-1)


def test_the_clipped_surrogate_of_a_hand_worked_case():
  # Ratios e^0.5 = 1.65, e^-0.5 = 0.61, 1.1 and 1; advantages +2, +1, -1, -3; epsilon 0.2.
  log_prob = torch.tensor([0.5, -0.5, np.log(1.1), 0.0])
  advantage = torch.tensor([2.0, 1.0, -1.0, -3.0])
  loss, ratio, log_ratio = ppo.clipped_surrogate(log_prob, torch.zeros(4), advantage, 0.2)
  # min(r A, clip(r) A) per sample: the clip caps the gain of a positive advantage at 1.2 A and
  # never lifts a ratio below 1 - eps (the unclipped r A is lower): 2.4, 0.607, -1.1, -3.
  expected = -np.mean([1.2 * 2.0, np.exp(-0.5) * 1.0, -1.1, -3.0])
  assert float(loss) == pytest.approx(expected, rel=1e-6)
  torch.testing.assert_close(log_ratio, log_prob)
  torch.testing.assert_close(ratio, log_prob.exp())
  # A ratio below 1 - eps with a negative advantage is held at 1 - eps: the loss takes 0.8.
  low, _, _ = ppo.clipped_surrogate(torch.tensor([np.log(0.5)]), torch.zeros(1),
                                    torch.tensor([-1.0]), 0.2)
  assert float(low) == pytest.approx(0.8, rel=1e-6)  # -min(-0.5, -0.8).


def test_the_value_loss_and_the_entropy_bonus_of_a_hand_worked_case():
  assert float(ppo.value_loss(torch.tensor([1.0, 3.0]), torch.tensor([2.0, 0.0]))) == (
      pytest.approx(0.5 * (1 + 9) / 2))
  config = ppo.PPOConfig(value_cost=0.5, entropy_cost=0.1)
  total = ppo.total_loss(torch.tensor(1.0), torch.tensor(4.0), torch.tensor(2.0), config)
  assert float(total) == pytest.approx(1.0 + 0.5 * 4.0 - 0.1 * 2.0)  # More entropy: less loss.


def _log_std_after_one_update(entropy_cost):
  learner, _ = _reach_learner(entropy_cost=entropy_cost, num_epochs=1, num_minibatches=1)
  rollout = helpers.random_rollout(obs_dim=2, action_dim=1)
  learner.step(rollout)
  return float(learner.policy.log_std.detach().mean())


def test_the_entropy_bonus_widens_the_policy():
  # d entropy / d log_std is 1 per dimension: a bonus of 100 outweighs the rest of the loss, so
  # Adam's first step (the learning rate, 1e-3, along the gradient's sign) raises the log-std.
  start = float(_reach_learner()[0].policy.log_std.detach().mean())
  assert _log_std_after_one_update(100.0) == pytest.approx(start + 1e-3, abs=2e-4)


def test_the_value_warmup_leaves_an_adaptive_learning_rate_where_it_was():
  # The policy does not move in the warm-up, so its KL of 0 must not raise the step size.
  torch.manual_seed(0)
  learner, adder = _reach_learner(value_warmup_updates=5, target_kl=0.01)
  actor = actors.GaussianActor(networks.GaussianPolicy(learner.network_config), learner, adder)
  actor.update()
  logged = []
  agent = agent_lib.Agent(actor, learner, adder, on_update=logged.append)
  environment_loop.EnvironmentLoop(vector_env.batched(fake_envs.make_reach, 8), agent).run(
      num_steps=8 * 32 * 5)
  assert [m['learning_rate'] for m in logged] == [1e-3] * 5


def test_the_value_network_takes_its_own_layers():
  learner, _ = _reach_learner(value_hidden=(32, 8))
  sizes = [layer.out_features for layer in learner.value.net.hidden]
  assert sizes == [32, 8] and learner.policy.mean.hidden[0].out_features == 16
  default, _ = _reach_learner()
  assert [layer.out_features for layer in default.value.net.hidden] == [16, 16]


def test_a_checkpoint_of_other_value_layers_is_refused_and_an_old_one_restores():
  wide, _ = _reach_learner(value_hidden=(32,))
  state = wide.save()
  assert state['value_hidden'] == [32]
  narrow, _ = _reach_learner()
  with pytest.raises(ValueError, match='value layers'):
    narrow.restore(state)
  old = narrow.save()
  del old['value_hidden']  # Checkpoints written before value_hidden: the policy's layers.
  _reach_learner()[0].restore(old)


def _small_learner(total_updates=None, **overrides):
  config = ppo.PPOConfig(**dict(dict(rollout_length=6, num_epochs=2, num_minibatches=2,
                                     learning_rate=1e-3, entropy_cost=0.01, value_cost=0.5,
                                     reward_scale=0.5, max_grad_norm=0.5), **overrides))
  network = networks.NetworkConfig(obs_keys=('state',), obs_dim=3, action_dim=2, hidden=(8,))
  return ppo.PPOLearner(network, adders.RolloutAdder(6), config, seed=3,
                        total_updates=total_updates)


def _small_rollout(learner, seed=0):
  """6 steps x 2 environments; old log-probs near the policy's, so some ratios are clipped."""
  rollout = helpers.random_rollout(obs_dim=3, action_dim=2, steps=6, seed=seed)
  with torch.no_grad():
    log_prob = learner.policy.distribution(torch.from_numpy(rollout['observation'])).log_prob(
        torch.from_numpy(rollout['action'])).sum(-1).numpy()
  noise = np.random.RandomState(seed + 1).normal(scale=0.3, size=(6, 2))
  rollout['log_prob'] = (log_prob + noise).astype(np.float32)
  return rollout


def _reference_step(learner, rollout, seed):
  """One PPO update written out from the paper on copies of the learner's networks; returns
  the copies and the means of what was measured per minibatch."""
  config = learner.config
  policy, value = copy.deepcopy(learner.policy), copy.deepcopy(learner.value)
  optimizer = torch.optim.Adam(list(policy.parameters()) + list(value.parameters()),
                               lr=config.learning_rate, eps=1e-5)
  samples = copy.deepcopy(learner)._prepare(rollout)
  n = samples['action'].shape[0]
  measured = collections.defaultdict(list)
  torch.manual_seed(seed)
  policy.train()
  for _ in range(config.num_epochs):
    for index in torch.randperm(n).tensor_split(config.num_minibatches):
      advantage = samples['advantage'][index]
      advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
      distribution = policy.distribution(samples['observation'][index])
      log_prob = distribution.log_prob(samples['action'][index]).sum(axis=1)
      ratio = torch.exp(log_prob - samples['log_prob'][index])
      policy_loss = -torch.minimum(
          ratio * advantage,
          torch.clamp(ratio, 1 - config.clip_epsilon, 1 + config.clip_epsilon) * advantage).mean()
      value_loss = 0.5 * ((value(samples['observation'][index]) -
                           samples['return'][index]) ** 2).mean()
      entropy = distribution.entropy().sum(axis=1).mean()
      optimizer.zero_grad()
      (policy_loss + config.value_cost * value_loss - config.entropy_cost * entropy).backward()
      norm = torch.nn.utils.clip_grad_norm_(policy.parameters(), config.max_grad_norm)
      torch.nn.utils.clip_grad_norm_(value.parameters(), config.max_grad_norm)
      optimizer.step()
      with torch.no_grad():
        measured['policy_loss'].append(float(policy_loss))
        measured['value_loss'].append(float(value_loss))
        measured['entropy'].append(float(entropy))
        measured['approx_kl'].append(float((ratio - 1 - torch.log(ratio)).mean()))
        measured['clip_fraction'].append(
            float(((ratio - 1).abs() > config.clip_epsilon).float().mean()))
        measured['policy_grad_norm'].append(float(norm))
  return policy, value, {k: np.mean(v) for k, v in measured.items()}, n


def test_one_update_is_the_papers_loss_written_out():
  learner = _small_learner()
  rollout = _small_rollout(learner)
  policy, value, expected, n = _reference_step(learner, rollout, seed=5)
  assert 0 < expected['clip_fraction'] < 1  # Both sides of the clip are in the test.
  torch.manual_seed(5)
  metrics = learner.step(rollout)
  for name, reference in expected.items():
    assert metrics[name] == pytest.approx(reference, rel=1e-4, abs=1e-6), name
  assert metrics['batch_size'] == n == 12 and metrics['learning_rate'] == 1e-3
  assert metrics['learner_updates'] == 1
  assert float(learner.policy.normalizer.count) > 12  # Its statistics took in the rollout.
  for ours, theirs in ((learner.policy, policy), (learner.value, value)):
    for (name, a), b in zip(ours.named_parameters(), theirs.parameters()):
      torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6, msg=name)


def test_the_learning_rate_falls_linearly_to_zero_over_the_updates():
  learner = _small_learner(total_updates=4)
  rollout = _small_rollout(learner)
  rates = [learner.step(rollout)['learning_rate'] for _ in range(6)]
  assert rates == pytest.approx([1e-3, 0.75e-3, 0.5e-3, 0.25e-3, 0.0, 0.0])
  assert learner.optimizer.param_groups[0]['lr'] == 0.0  # What the optimiser used.


def test_the_learning_rate_is_constant_without_annealing_or_under_a_kl_target():
  learner = _small_learner(total_updates=4, anneal_learning_rate=False)
  rollout = _small_rollout(learner)
  assert [learner.step(rollout)['learning_rate'] for _ in range(3)] == [1e-3] * 3
  # A KL target far above any step's KL raises the rate 1.5x a minibatch, unannealed.
  learner = _small_learner(total_updates=4, target_kl=1e6, num_epochs=1, learning_rate=1e-4)
  learner.step(rollout)
  assert learner.step(rollout)['learning_rate'] == pytest.approx(1e-4 * 1.5 ** 4)


def test_the_policy_is_built_by_make_policy():
  built = []

  def make_policy(config):
    built.append(networks.GaussianPolicy(config))
    return built[-1]

  network = networks.NetworkConfig(obs_keys=('state',), obs_dim=3, action_dim=2, hidden=(8,))
  learner = ppo.PPOLearner(network, adders.RolloutAdder(6), make_policy=make_policy)
  assert learner.policy is built[0]
