"""agents/learners/regression.py: regression fits its targets."""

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
