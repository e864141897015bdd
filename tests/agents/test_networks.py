"""agents/networks.py: the Gaussian policy's noise, on in training only, and its fast sampling."""

import dm_env
import numpy as np
import torch

from agents import networks
from agents import policies
from tests.agents.helpers import reach_network as _reach_network


def test_noise_is_on_in_training_and_off_in_evaluation():
  config = _reach_network(noise_obs=0.5, noise_hidden=0.5)
  noisy = networks.GaussianPolicy(config)
  clean = networks.GaussianPolicy(_reach_network())
  clean.load_state_dict(noisy.state_dict())
  obs = torch.randn(16, 2)
  noisy.train()
  assert not torch.allclose(noisy(obs), noisy(obs))
  noisy.eval()
  torch.testing.assert_close(noisy(obs), clean.eval()(obs))
  # load_policy's callable is deterministic: noise is off.
  function = policies.PolicyFunction(noisy, {})
  timestep = dm_env.restart({'state': np.array([0.3, -0.2])})
  np.testing.assert_array_equal(function(timestep), function(timestep))


def test_fast_sampling_log_prob_matches_torch_normal():
  policy = networks.GaussianPolicy(_reach_network())
  obs = torch.randn(32, 2)
  action, log_prob = policy.sample(obs)
  expected = policy.distribution(obs).log_prob(action).sum(-1)
  torch.testing.assert_close(log_prob, expected)


def test_tanh_in_the_update_is_tanh_to_float_rounding_and_elsewhere_is_torch_tanh():
  tanh = networks.Tanh()
  x = torch.linspace(-12, 12, 4001, requires_grad=True)
  y = tanh(x)
  y.sum().backward()
  with torch.no_grad():
    assert not torch.equal(y, torch.tanh(x))  # The update's identity, not torch.tanh.
    assert (y - torch.tanh(x)).abs().max() <= 2.5e-7
    assert (x.grad - (1 - torch.tanh(x) ** 2)).abs().max() <= 5e-7
    # Acting (no autograd) is torch.tanh, so a rollout is what it was, bit for bit.
    assert torch.equal(tanh(x), torch.tanh(x))
  assert torch.equal(tanh(x.detach()), torch.tanh(x.detach()))
  tanh.eval()
  assert torch.equal(tanh(x), torch.tanh(x))  # A saved policy acts as it did, bit for bit.
