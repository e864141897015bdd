"""agents/learners/on_policy.py: generalized advantages, explained variance and the samples,
by hand."""

import numpy as np
import pytest
import torch

from agents import adders
from agents import networks
from agents.learners import on_policy
from tests.agents import helpers


def test_generalized_advantages_by_hand():
  t = lambda *v: torch.tensor(v, dtype=torch.float32)[:, None]
  rewards, values = t(1, 1, 1), t(0, 0, 0)
  # Truncation at the end: the final observation's value (5) is bootstrapped.
  advantages = on_policy.generalized_advantages(
      rewards, values, t(0, 0, 5), t(1, 1, 1), t(0, 0, 1), gamma=0.5, lam=1.0)
  np.testing.assert_allclose(advantages[:, 0], [2.375, 2.75, 3.5])
  # A termination (discount 0) bootstraps nothing.
  advantages = on_policy.generalized_advantages(
      rewards, values, t(0, 0, 5), t(1, 1, 0), t(0, 0, 1), gamma=0.5, lam=1.0)
  np.testing.assert_allclose(advantages[:, 0], [1.75, 1.5, 1.0])
  # An episode boundary after step 0 cuts the trace; lambda = 0 gives one-step TD errors.
  advantages = on_policy.generalized_advantages(
      rewards, t(1, 1, 1), t(2, 2, 2), t(1, 1, 1), t(1, 0, 0), gamma=0.5, lam=0.0)
  np.testing.assert_allclose(advantages[:, 0], [1.0, 1.0, 1.0])


def test_generalized_advantages_cut_the_trace_at_a_mid_batch_boundary():
  # An episode ends at t=1, inside the batch, by its time limit (discount 1); t=2 is the step that
  # only resets (reward 0). gamma = lambda = 0.5, so gamma * lambda = 0.25.
  t = lambda *v: torch.tensor(v, dtype=torch.float32)[:, None]
  rewards, values, next_values = t(1, 1, 0, 1), t(1, 2, 4, 0), t(2, 4, 0, 3)
  next_last = t(0, 1, 0, 0)
  # delta = r + gamma * discount * V(next) - V = [1, 1, -4, 2.5].
  advantages = on_policy.generalized_advantages(
      rewards, values, next_values, t(1, 1, 1, 1), next_last, gamma=0.5, lam=0.5)
  # A3 = 2.5; A2 = -4 + 0.25 * 2.5; A1 = 1, the trace cut (uncut: 0.15625); A0 = 1 + 0.25 * A1.
  np.testing.assert_allclose(advantages[:, 0], [1.25, 1.0, -3.375, 2.5])
  # The same boundary as a fall (discount 0): nothing is bootstrapped from V(next) = 4.
  advantages = on_policy.generalized_advantages(
      rewards, values, next_values, t(1, 0, 1, 1), next_last, gamma=0.5, lam=0.5)
  np.testing.assert_allclose(advantages[:, 0], [0.75, -1.0, -3.375, 2.5])


def test_advantages_of_a_rollout_of_one_step():
  t = lambda *v: torch.tensor(v, dtype=torch.float32)[:, None]
  advantages = on_policy.generalized_advantages(t(1), t(0.5), t(2), t(1), t(0), gamma=0.5, lam=1.0)
  np.testing.assert_allclose(advantages[:, 0], [1 + 0.5 * 2 - 0.5])


def test_explained_variance_by_hand():
  target = torch.tensor([0.0, 1.0, 0.0, 1.0])  # Variance 1/3: below 1 on purpose.
  predicted = torch.tensor([0.0, 0.5, 0.5, 1.0])  # Errors 0, .5, -.5, 0: variance 1/6.
  assert on_policy.explained_variance(predicted, target) == pytest.approx(1 - (1 / 6) / (1 / 3))
  # A constant target has nothing to explain, however wrong the prediction.
  assert np.isnan(on_policy.explained_variance(torch.tensor([0.0, 1.0, 2.0]), torch.ones(3)))


class _Learner(on_policy.OnPolicyLearner):
  """What the methods share, with no update of its own."""

  def step(self, rollout=None):
    raise NotImplementedError


def _learner(**kwargs):
  config = networks.NetworkConfig(obs_keys=('state',), obs_dim=3, action_dim=2, hidden=(8,))
  return _Learner(config, adders.RolloutAdder(4), 1e-3, 0.9, 0.8, **kwargs)


def _rollout():
  rollout = helpers.random_rollout(obs_dim=3, action_dim=2)
  rollout['valid'][3, 1] = 0  # A step after a run's end: left out.
  return rollout


def test_the_samples_are_the_valid_steps_with_scaled_rewards_advantages_and_returns():
  learner = _learner(reward_scale=0.1)
  rollout = _rollout()
  samples = learner._prepare(rollout)  # pylint: disable=protected-access
  obs = torch.from_numpy(rollout['observation'])
  with torch.no_grad():
    values = learner.value(obs)
    next_values = torch.cat([values[1:], learner.value(torch.from_numpy(
        rollout['bootstrap_observation']['state']))[None]])
  advantages = on_policy.generalized_advantages(
      torch.from_numpy(rollout['reward']) * 0.1, values, next_values, torch.ones(4, 2),
      torch.zeros(4, 2), 0.9, 0.8)
  keep = [(t, b) for t in range(4) for b in range(2) if (t, b) != (3, 1)]
  assert samples['action'].shape == (7, 2)
  for name, full in (('observation', obs), ('advantage', advantages), ('value', values),
                     ('return', advantages + values),
                     ('log_prob', torch.from_numpy(rollout['log_prob']))):
    torch.testing.assert_close(samples[name], torch.stack([full[t, b] for t, b in keep]),
                               msg=name)


def test_the_defaults_seed_0_reward_scale_1_and_the_given_learning_rate():
  a, b = _learner(), _learner(seed=0)
  for x, y in zip(a.policy.parameters(), b.policy.parameters()):
    assert torch.equal(x, y)
  samples = a._prepare(_rollout())  # pylint: disable=protected-access
  unscaled = _learner(reward_scale=1.0)._prepare(_rollout())  # pylint: disable=protected-access
  torch.testing.assert_close(samples['advantage'], unscaled['advantage'])
  assert a.optimizer.param_groups[0]['lr'] == 1e-3


def test_finishing_an_update_counts_it_and_updates_the_statistics_by_default():
  learner = _learner()
  samples = learner._prepare(_rollout())  # pylint: disable=protected-access
  metrics = learner._finish(samples, {})  # pylint: disable=protected-access
  assert metrics['learner_updates'] == learner.num_updates == 1
  assert float(learner.policy.normalizer.count) > 1  # Updated with the 7 samples.
  kept = _learner()
  kept._finish(samples, {}, update_normalizer=False)  # pylint: disable=protected-access
  assert float(kept.policy.normalizer.count) < 1


def test_variables_and_the_update_count_round_trip():
  learner = _learner()
  policy, value = learner.get_variables(['policy', 'value'])
  assert set(policy) == set(learner.policy.state_dict())
  assert set(value) == set(learner.value.state_dict())
  learner.num_updates = 7
  restored = _learner()
  restored.restore(learner.save())
  assert restored.num_updates == 7
