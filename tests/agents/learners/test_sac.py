"""agents/learners/sac.py: the SAC learner, its squashed-Gaussian policy and its actor.

The replay table and adder it learns from are tested in tests/agents/adders/test_replay.py.
"""

import io

import numpy as np
import pytest
import torch

from agents import agent as agent_lib
from agents import environment_loop
from agents import networks
from agents.adders import replay
from agents.envs import vector_env
from agents.learners import sac
from tests import fake_envs
from tests.agents.helpers import one_thread  # pylint: disable=unused-import  (autouse)
from tests.agents.helpers import transitions as _transitions


def _network(obs_dim=3, action_dim=2, hidden=(32, 32)):
  return networks.NetworkConfig(obs_keys=('x',), obs_dim=obs_dim, action_dim=action_dim,
                                hidden=hidden, activation='relu')


def _random_transitions(rng, n):
  return replay.Transitions(
      rng.normal(size=(n, 3)).astype(np.float32), rng.uniform(-1, 1, (n, 2)).astype(np.float32),
      rng.uniform(size=n).astype(np.float32), (rng.uniform(size=n) > 0.1).astype(np.float32),
      rng.normal(size=(n, 3)).astype(np.float32))


def _filled_learner(matmul_precision='highest', seed=0, table=None, **overrides):
  config = sac.SACConfig(batch_size=16, warmup_steps=64, hidden=(32, 32),
                         matmul_precision=matmul_precision, **overrides)
  if table is None:
    table = replay.ReplayTable(1000, 3, 2)
    table.add(_random_transitions(np.random.default_rng(seed), 96))
  return sac.SACLearner(_network(), table, config, seed=seed), table


def test_learner_waits_for_warmup_then_changes_weights():
  table = replay.ReplayTable(1000, 3, 2)
  rng = np.random.default_rng(0)
  table.add(_random_transitions(rng, 50))
  learner, _ = _filled_learner(table=table)
  assert learner.step() == {}  # 50 transitions: still warming up.
  table.add(_random_transitions(rng, 46))
  before = {k: v.clone() for k, v in learner.save()['policy'].items()}
  critic = [p.detach().clone() for p in learner.critic.parameters()]
  target = [p.detach().clone() for p in learner.target_critic.parameters()]
  metrics = learner.step()
  assert metrics['updates'] == 96 - 64 and learner.num_updates == 32
  for name in ('critic_loss', 'actor_loss', 'alpha', 'entropy', 'q'):
    assert np.isfinite(metrics[name]), name
  assert metrics['alpha'] != 1.0  # The temperature moved too.
  after = learner.get_variables(['policy'])[0]
  assert any(not torch.equal(before[k], after[k]) for k in before if 'weight' in k)
  assert all(not torch.equal(a, p) for a, p in zip(critic, learner.critic.parameters()))
  for old, new, online in zip(target, learner.target_critic.parameters(),
                              learner.critic.parameters()):
    assert not torch.equal(old, new)
    # Polyak averaging: the target moved towards the critic, and only a little.
    assert (new - old).abs().max() < (online.detach() - old).abs().max()
  assert learner.step() == {}  # Nothing new in the table, so nothing is due.
  table.add(_random_transitions(rng, 3))
  assert learner.step()['updates'] == 3


def test_utd_and_actor_every():
  learner, table = _filled_learner(utd=0.5, actor_every=2)
  assert learner.step()['updates'] == 16  # Half an update per transition past the warm-up.
  table.add(_random_transitions(np.random.default_rng(1), 3))
  assert learner.step()['updates'] == 1
  assert learner._credit == 0.5  # pylint: disable=protected-access
  policy = {k: v.clone() for k, v in learner.policy.state_dict().items()}
  assert learner.num_updates == 17  # So the next update, the 18th, is one the actor sits out.
  table.add(_random_transitions(np.random.default_rng(2), 1))
  assert learner.step()['updates'] == 1
  for name, value in learner.policy.state_dict().items():
    assert torch.equal(value, policy[name]) or 'normalizer' in name, name


def test_resume_with_an_empty_table_refills_it_first():
  learner, _ = _filled_learner()
  learner.step()
  state = learner.save()
  table = replay.ReplayTable(1000, 3, 2)
  resumed, _ = _filled_learner(table=table)
  resumed.restore(state)
  rng = np.random.default_rng(3)
  table.add(_random_transitions(rng, 60))
  assert resumed.step() == {}  # Refilling: fewer than warmup_steps transitions.
  table.add(_random_transitions(rng, 10))
  assert resumed.step()['updates'] == 70 - 64
  assert resumed.num_updates == 32 + 6


def test_save_load_restore_gives_identical_updates():
  learner, table = _filled_learner()
  learner.step()
  buffer = io.BytesIO()
  torch.save(learner.save(), buffer)
  buffer.seek(0)
  state = torch.load(buffer, weights_only=True)

  more = _transitions(np.linspace(0, 1, 20), observation_size=3, action_size=2)
  table.add(more)
  expected = learner.step()
  expected_policy = learner.get_variables(['policy'])[0]

  other, _ = _filled_learner(seed=1, table=table)
  other.restore(state)
  # The table is shared, so `other` sees what `learner` saw after the checkpoint.
  assert other.step() == expected
  for name, value in other.get_variables(['policy'])[0].items():
    torch.testing.assert_close(value, expected_policy[name], rtol=0, atol=0)


def test_config_round_trips_through_plain_values():
  config = sac.SACConfig(hidden=(64, 32), n_step=3)
  assert sac.SACConfig.from_dict(config.to_dict()) == config


def test_restore_rejects_another_network():
  learner, _ = _filled_learner()
  state = learner.save()
  state['network_config'] = dict(state['network_config'], obs_dim=5)
  with pytest.raises(ValueError, match='network'):
    learner.restore(state)


def test_twin_critic_members_are_independent_networks():
  torch.manual_seed(0)
  critic = sac.TwinCritic(5, (64, 64))
  features, action = torch.randn(128, 3), torch.rand(128, 2)
  q = critic(features, action)
  assert q.shape == (2, 128)
  for member in range(2):  # Each member is an ordinary ReLU MLP.
    x = torch.cat([features, action], -1)
    for w, b in list(zip(critic.weights, critic.biases))[:-1]:
      x = torch.relu(x @ w[member] + b[member])
    expected = x @ critic.weights[-1][member, 0] + critic.biases[-1][member, 0]
    torch.testing.assert_close(q[member], expected)


@pytest.mark.parametrize('update_actor', [True, False])
def test_update_has_the_textbook_gradients(update_actor):
  """One update's target and gradients equal SAC's losses written out plainly, one by one."""
  learner, table = _filled_learner()
  batch = {k: torch.from_numpy(v) for k, v in
           table.sample((16,), np.random.default_rng(0)).items()}
  policy, critic, target_critic = learner.policy, learner.critic, learner.target_critic
  s, s_next = policy.normalizer(batch['observation']), policy.normalizer(batch['next_observation'])
  r, a, boot = batch['reward'], batch['action'], batch['discount'] * 0.99
  noise = torch.randn(32, 2, generator=torch.Generator().manual_seed(0))
  alpha = learner.log_alpha.detach().exp()

  with torch.no_grad():
    next_action, next_log_prob = policy.sample_features(s_next, noise[:16])
    y = r + boot * (target_critic(s_next, next_action).amin(0) - alpha * next_log_prob)
  critic_loss = 0.5 * (critic(s, a) - y).pow(2).mean(-1).sum()
  expected = dict(zip(critic.parameters(), torch.autograd.grad(critic_loss,
                                                                 list(critic.parameters()))))
  if update_actor:
    new_action, log_prob = policy.sample_features(s, noise[16:])
    actor_loss = (alpha * log_prob - critic(s, new_action).amin(0)).mean()
    expected.update(zip(policy.parameters(), torch.autograd.grad(
        actor_loss, list(policy.parameters()), allow_unused=True)))
    alpha_loss = -(learner.log_alpha * (log_prob.detach() + learner._target_entropy)).mean()  # pylint: disable=protected-access
    expected[learner.log_alpha] = torch.autograd.grad(alpha_loss, learner.log_alpha)[0]

  learner.optimizer.step = lambda: None  # Keep the gradients and the weights as they are.
  # pylint: disable=protected-access
  target = learner._target(s_next, r, boot, noise[:16])
  torch.testing.assert_close(target, y)
  learner._update(s, a, target, noise[16:], update_actor)
  for parameter, grad in expected.items():
    if grad is not None:
      torch.testing.assert_close(parameter.grad, grad, rtol=1e-5, atol=1e-6)
  if not update_actor:
    assert all(p.grad is None for p in policy.parameters()) and learner.log_alpha.grad is None


def test_reduced_matmul_precision_is_scoped_to_the_learner():
  learner, _ = _filled_learner(matmul_precision='medium')
  torch.set_float32_matmul_precision('highest')
  assert learner.step()['updates'] == 32
  assert torch.get_float32_matmul_precision() == 'highest'


def test_squashed_gaussian_policy_acts_in_bounds_with_the_right_log_prob():
  torch.manual_seed(0)
  policy = sac.SquashedGaussianPolicy(_network())
  with torch.no_grad():
    policy.net.out.weight.mul_(1000)  # Large pre-tanh values, to test the bounds and stability.
  obs = 10 * torch.randn(512, 3)
  action = policy(obs)
  sample, log_prob = policy.sample(obs)
  assert action.shape == sample.shape == (512, 2) and log_prob.shape == (512,)
  assert action.abs().max() <= 1 and sample.abs().max() <= 1
  assert torch.isfinite(log_prob).all()

  # With modest values, the log-probability matches torch's tanh-transformed Normal.
  policy = sac.SquashedGaussianPolicy(_network())
  noise = torch.randn(64, 2)
  sample, log_prob = policy.sample(obs[:64] / 10, noise)
  features = policy.normalizer(obs[:64] / 10)
  mean, log_std = policy._heads(features)  # pylint: disable=protected-access
  distribution = torch.distributions.TransformedDistribution(
      torch.distributions.Normal(mean, log_std.exp()), torch.distributions.TanhTransform())
  u = mean + noise * log_std.exp()
  torch.testing.assert_close(sample, torch.tanh(u))
  torch.testing.assert_close(log_prob, distribution.log_prob(torch.tanh(u)).sum(-1), rtol=1e-4,
                             atol=1e-3)


def test_agent_runs_in_the_environment_loop_and_learns_after_warmup():
  config = sac.SACConfig(batch_size=32, warmup_steps=100, hidden=(32, 32))
  environment = vector_env.batched(fake_envs.make_reach, 4)
  network = sac.network_config(['state'], 2, 1, config)
  table = replay.ReplayTable(10_000, 2, 1)
  learner = sac.SACLearner(network, table, config)
  actor = sac.SACActor(sac.SquashedGaussianPolicy(network), learner,
                       replay.ReplayAdder(table, ['state']), warmup_steps=100)
  logged = []
  loop = environment_loop.EnvironmentLoop(
      environment, agent_lib.Agent(actor, learner, on_update=logged.append))
  loop.run(num_steps=100)
  assert not logged and table.num_added == 100  # 25 batch steps of 4: only warm-up so far.
  loop.run(num_steps=200)
  # A reach episode is 20 steps, so 15 resets happened; none of them was stored.
  assert table.num_added == actor.num_steps == 300
  assert logged and learner.num_updates == 300 - 100
  # The actor acts with the learner's latest weights.
  for name, value in actor._policy.state_dict().items():  # pylint: disable=protected-access
    torch.testing.assert_close(value, learner.policy.state_dict()[name])


def _constant_table(discount, reward=0.7, n=96):
  rng = np.random.default_rng(3)
  table = replay.ReplayTable(1000, 3, 2)
  table.add(replay.Transitions(
      rng.normal(size=(n, 3)).astype(np.float32), rng.uniform(-1, 1, (n, 2)).astype(np.float32),
      np.full(n, reward, np.float32), np.full(n, discount, np.float32),
      rng.normal(size=(n, 3)).astype(np.float32)))
  return table


def test_the_target_of_a_fall_is_the_reward_and_a_time_limit_bootstraps():
  # A fall is stored with discount 0: the target is the (scaled) reward, nothing after it.
  learner, _ = _filled_learner(table=_constant_table(0.0), reward_scale=2.0)
  metrics = learner.step()
  assert metrics['target_q'] == pytest.approx(2.0 * 0.7, rel=1e-6)
  # A time limit keeps discount 1: the target adds gamma times the next state's soft value.
  learner, table = _filled_learner(table=_constant_table(1.0), reward_scale=2.0)
  metrics = learner.step()
  # The next states' soft values, after the step (Polyak's tau of 0.005 moved the critics little).
  with torch.no_grad():
    s_next = learner.policy.normalizer(torch.from_numpy(table.newest(96)['next_observation']))
    action, log_prob = learner.policy.sample_features(s_next, torch.randn(96, 2))
    soft = (learner.target_critic(s_next, action).amin(0)
            - learner.log_alpha.exp() * log_prob)
  bootstrap = metrics['target_q'] - 2.0 * 0.7
  # The sampled batch and noise differ from this estimate's, so compare with its spread.
  assert abs(bootstrap - 0.99 * float(soft.mean())) < 4 * float(soft.std()) + 1e-3
  assert abs(bootstrap) > 1e-3


def test_the_target_is_the_scaled_reward_plus_the_discounted_next_value():
  # Frozen target critics (tau 0) that answer 1 everywhere, a temperature that stays ~0 and a
  # policy of ~0 spread: y = 2 * 0.7 + 0.99 * 1 on every sample.
  learner, _ = _filled_learner(table=_constant_table(1.0), reward_scale=2.0, tau=0.0,
                               initial_alpha=1e-8, alpha_learning_rate=0.0,
                               log_std_bounds=(-20.0, -20.0))
  with torch.no_grad():
    learner.target_critic.weights[-1].zero_()
    learner.target_critic.biases[-1].fill_(1.0)
  metrics = learner.step()
  assert metrics['target_q'] == pytest.approx(2.0 * 0.7 + 0.99 * 1.0, rel=1e-5)
  # A spread of e^-20 puts the density far above 1: the entropy, -E[log pi], is far below 0.
  assert metrics['entropy'] < -30


def test_the_network_is_relu_layers_of_the_configs_sizes():
  config = sac.network_config(('x',), 3, 2, sac.SACConfig(hidden=(16, 8)))
  assert config.hidden == (16, 8) and config.activation == 'relu'


def test_the_policy_squashes_its_log_std_into_the_bounds_and_acts_tanh_of_its_mean():
  config = _network(action_dim=3, hidden=(8,))
  policy = sac.SquashedGaussianPolicy(config, log_std_bounds=(-4.0, 1.0))
  with torch.no_grad():
    policy.net.out.weight.zero_()
    policy.net.out.bias.copy_(torch.tensor([0.5, -0.2, 0.1, 0.0, 30.0, -30.0]))
  mean, log_std = policy._heads(torch.zeros(1, 3))  # pylint: disable=protected-access
  torch.testing.assert_close(mean, torch.tensor([[0.5, -0.2, 0.1]]))
  torch.testing.assert_close(log_std, torch.tensor([[-1.5, 1.0, -4.0]]))  # Mid, high, low.
  torch.testing.assert_close(policy(torch.zeros(1, 3)), torch.tanh(mean))


def test_the_policy_network_is_the_configs_with_a_small_last_layer():
  config = networks.NetworkConfig(obs_keys=('x',), obs_dim=3, action_dim=2, hidden=(8,),
                                  activation='relu', noise_hidden=0.1)
  torch.manual_seed(0)
  policy = sac.SquashedGaussianPolicy(config)
  torch.manual_seed(0)
  expected = networks.NoisyMLP(3, (8,), 4, 'relu', 0.1, out_gain=0.01)
  assert policy.net.noise_hidden == 0.1
  for a, b in zip(policy.net.parameters(), expected.parameters()):
    assert torch.equal(a, b)


def test_the_twin_critics_layers_and_their_uniform_initialisation():
  torch.manual_seed(0)
  critic = sac.TwinCritic(5, (2, 16))
  assert [tuple(w.shape) for w in critic.weights] == [(2, 5, 2), (2, 2, 16), (2, 1, 16)]
  assert [tuple(b.shape) for b in critic.biases] == [(2, 1, 2), (2, 1, 16), (2, 1, 1)]
  for fan_in, w, b in zip((5, 2, 16), critic.weights, critic.biases):
    bound = 1 / np.sqrt(fan_in)  # nn.Linear's: U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
    for x in (w.detach(), b.detach()):
      assert float(x.abs().max()) <= bound
    assert float(w.detach().min()) < 0 < float(w.detach().max())
  assert float(critic.biases[1].detach().min()) < 0 < float(critic.biases[1].detach().max())


def test_the_learner_is_built_from_its_config():
  # Rates other than Adam's default (1e-3), so that a group without its own would show.
  config = sac.SACConfig(batch_size=16, warmup_steps=64, hidden=(32, 32), critic_learning_rate=4e-3,
                         actor_learning_rate=2e-3, alpha_learning_rate=3e-3,
                         log_std_bounds=(-3.0, 1.0))
  learner = sac.SACLearner(_network(), replay.ReplayTable(1000, 3, 2), config)
  assert [g['lr'] for g in learner.optimizer.param_groups] == [4e-3, 2e-3, 3e-3]
  assert not any(p.requires_grad for p in learner.target_critic.parameters())
  assert learner.policy._low == -3.0 and learner.policy._high == 1.0  # pylint: disable=protected-access
  assert learner._target_entropy == -2.0  # pylint: disable=protected-access
  other = sac.SACLearner(_network(), replay.ReplayTable(1000, 3, 2),
                         sac.SACConfig(hidden=(32, 32), target_entropy=-0.5))
  assert other._target_entropy == -0.5  # pylint: disable=protected-access
  assert set(learner.get_variables(['critic'])[0]) == set(learner.critic.state_dict())
  state = learner.save()
  assert sac.SACConfig.from_dict(state['config']) == config
  assert state['config']['hidden'] == [32, 32]  # Plain values: a list, not a tuple.


def test_the_seed_draws_the_networks_0_by_default():
  build = lambda **seed: sac.SACLearner(_network(), replay.ReplayTable(10, 3, 2),
                                        sac.SACConfig(hidden=(32, 32)), **seed)
  weights = lambda learner: torch.cat([p.detach().reshape(-1) for p in learner.policy.parameters()])
  assert torch.equal(weights(build()), weights(build(seed=0)))
  assert not torch.equal(weights(build(seed=0)), weights(build(seed=3)))


def test_two_learners_of_one_seed_make_the_same_updates():
  table = replay.ReplayTable(1000, 3, 2)
  table.add(_random_transitions(np.random.default_rng(0), 96))
  a, _ = _filled_learner(table=table)
  b, _ = _filled_learner(table=table)
  metrics = a.step()
  assert metrics == b.step() and metrics['learner_updates'] == a.num_updates == 32
  for x, y in zip(a.policy.parameters(), b.policy.parameters()):
    assert torch.equal(x, y)


def test_the_normaliser_sees_every_transition_from_the_first():
  learner, _ = _filled_learner()
  learner.step()
  assert float(learner.policy.normalizer.count) == pytest.approx(96, abs=1e-3)


def test_the_actor_samples_from_the_policy_by_default_and_acts_its_mean_when_asked():
  policy = sac.SquashedGaussianPolicy(_network())
  obs = {'x': np.random.default_rng(0).normal(size=(4, 3)).astype(np.float32)}
  torch.manual_seed(7)
  action = sac.SACActor(policy).select_action(obs)  # No warm-up by default: the policy's.
  torch.manual_seed(7)
  with torch.no_grad():
    np.testing.assert_array_equal(action, policy.sample(torch.from_numpy(obs['x']))[0].numpy())
    np.testing.assert_array_equal(sac.SACActor(policy, deterministic=True).select_action(obs),
                                  policy(torch.from_numpy(obs['x'])).numpy())
  # The warm-up's uniform actions come from the seed, 0 by default.
  warm = lambda **seed: sac.SACActor(policy, warmup_steps=5, **seed).select_action(obs)
  np.testing.assert_array_equal(warm(), warm(seed=0))
  assert not np.array_equal(warm(seed=0), warm(seed=1))
