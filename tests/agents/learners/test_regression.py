"""agents/learners/regression.py: regression fits its targets."""

import pytest
import torch

from agents import networks
from agents.learners import regression


def test_regression_fits_the_targets():
  torch.manual_seed(0)
  policy = networks.GaussianPolicy(networks.NetworkConfig(('x',), 3, 2, hidden=(32,)))
  inputs = torch.randn(2000, 3) * 3 + 1
  targets = torch.tanh(inputs[:, :2] * 0.3 - inputs[:, 2:] * 0.2)
  with torch.no_grad():
    before = float((policy(inputs) - targets).pow(2).sum(-1).mean())
  loss = regression.regress(policy, inputs.numpy(), targets.numpy(), epochs=40, batch_size=128,
                            learning_rate=3e-3)
  assert loss < 0.01 < before, (loss, before)


def test_clipped_regression_fits_the_action_taken_and_can_keep_the_normaliser():
  torch.manual_seed(0)
  policy = networks.GaussianPolicy(networks.NetworkConfig(('x',), 3, 2, hidden=(32,)))
  with torch.no_grad():
    policy.mean.out.bias.fill_(3.0)  # Means far beyond the range: the actions are all +1.
  inputs = torch.randn(500, 3)
  targets = torch.ones(500, 2)  # What it does already.
  count = policy.normalizer.count.clone()
  loss = regression.regress(policy, inputs.numpy(), targets.numpy(), epochs=2, batch_size=100,
                            learning_rate=1e-3, update_normalizer=False, clipped=True)
  assert loss == 0.0  # The clipped actions match: nothing to fit.
  assert torch.equal(policy.normalizer.count, count)
  # A plain MSE sees the same network as far off: it would pull the means in.
  plain = regression.regress(policy, inputs.numpy(), targets.numpy(), epochs=1, batch_size=100,
                             learning_rate=1e-3)
  assert plain > 1.0
  assert not torch.equal(policy.normalizer.count, count)
  # Inside the range the clip passes the gradient on: a target of 0.5 is reached.
  loss = regression.regress(policy, inputs.numpy(), torch.full((500, 2), 0.5).numpy(),
                            epochs=60, batch_size=100, learning_rate=3e-3, clipped=True)
  assert loss < 0.01, loss


def test_the_loss_is_the_summed_squared_error_per_sample_of_a_hand_worked_case():
  policy = networks.GaussianPolicy(networks.NetworkConfig(('x',), 3, 2, hidden=(8,)))
  with torch.no_grad():  # A constant mean of (0.5, -1): the loss is known whatever the inputs.
    policy.mean.out.weight.zero_()
    policy.mean.out.bias.copy_(torch.tensor([0.5, -1.0]))
  targets = torch.tensor([[1.5, -1.0], [0.5, 1.0], [-0.5, 0.0], [0.5, -1.0]])
  # Per sample: 1, 4, 1 + 1, 0; the mean is 7 / 4. lr 0 leaves the policy as it is.
  loss = regression.regress(policy, torch.randn(4, 3).numpy(), targets.numpy(), epochs=1,
                            batch_size=4, learning_rate=0.0, update_normalizer=False)
  assert loss == pytest.approx(7 / 4, rel=1e-6)
  # The clipped fit scores the action taken: a mean of 3 acts as 1.
  with torch.no_grad():
    policy.mean.out.bias.copy_(torch.tensor([3.0, -1.0]))
  clipped = regression.regress(policy, torch.randn(4, 3).numpy(), targets.numpy(), epochs=1,
                               batch_size=4, learning_rate=0.0, update_normalizer=False,
                               clipped=True)
  # Errors of (1, -1): 0.25, 0.25 + 4, 2.25 + 1, 0.25; the mean is 8 / 4.
  assert clipped == pytest.approx(8 / 4, rel=1e-6)


def _constant_policy(bias):
  policy = networks.GaussianPolicy(networks.NetworkConfig(('x',), 3, 2, hidden=(8,)))
  with torch.no_grad():
    policy.mean.out.weight.zero_()
    policy.mean.out.bias.copy_(torch.tensor(bias))
  return policy


def test_the_clip_holds_means_below_the_range_at_minus_one():
  targets = torch.tensor([[-1.0, -1.0], [-1.0, 0.0]])
  # A mean of -3 acts as -1: errors (0, 0) and (0, 1).
  loss = regression.regress(_constant_policy([-3.0, -3.0]), torch.randn(2, 3).numpy(),
                            targets.numpy(), epochs=1, batch_size=2, learning_rate=0.0,
                            update_normalizer=False, clipped=True)
  assert loss == pytest.approx(1 / 2, rel=1e-6)


def test_no_epochs_fit_nothing_and_score_zero():
  policy = _constant_policy([0.5, -1.0])
  loss = regression.regress(policy, torch.randn(4, 3).numpy(), torch.zeros(4, 2).numpy(),
                            epochs=0, batch_size=4, learning_rate=1e-3)
  assert loss == 0.0


def test_the_minibatches_come_from_the_seed_alone():
  inputs, targets = torch.randn(64, 3), torch.randn(64, 2).clamp(-1, 1)
  def fit(**seed):
    torch.manual_seed(1)
    policy = networks.GaussianPolicy(networks.NetworkConfig(('x',), 3, 2, hidden=(8,)))
    regression.regress(policy, inputs.numpy(), targets.numpy(), epochs=2, batch_size=8,
                       learning_rate=1e-2, **seed)
    return torch.cat([p.detach().reshape(-1) for p in policy.parameters()]), torch.rand(1)
  (default, after), (zero, _), (one, _) = fit(), fit(seed=0), fit(seed=1)
  assert torch.equal(default, zero) and not torch.equal(default, one)  # seed 0 by default,
  torch.manual_seed(1)
  networks.GaussianPolicy(networks.NetworkConfig(('x',), 3, 2, hidden=(8,)))
  assert torch.equal(after, torch.rand(1))  # and torch's global generator is left alone.
