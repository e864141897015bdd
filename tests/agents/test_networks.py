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
