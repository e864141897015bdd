"""Small MLP policies and value functions, with the observation normaliser they carry.

The normaliser's running statistics are buffers of the policy module, so a saved policy holds
everything it needs to act. Noise injection follows Mordatch et al. 2015: Gaussian noise on the
(normalised) observations and on every hidden layer's output, during training only.
"""

import dataclasses

import numpy as np
import torch
from torch import nn

from agents.envs import observations

def _sigmoid_tanh(x):
  return torch.sigmoid(2 * x).mul_(2).sub_(1)


class _SigmoidTanhFunction(torch.autograd.Function):
  """tanh(x) = 2 sigmoid(2x) - 1, with tanh's own gradient, (1 - y^2) g."""

  @staticmethod
  def forward(ctx, x):
    y = _sigmoid_tanh(x)
    ctx.save_for_backward(y)
    return y

  @staticmethod
  def backward(ctx, grad):
    y, = ctx.saved_tensors
    return torch.ops.aten.tanh_backward(grad, y)  # One fused kernel, as nn.Tanh's own.


class Tanh(nn.Module):
  """tanh, computed as 2 sigmoid(2x) - 1 where autograd records it: in the update.

  On this CPU build torch.tanh costs 8x torch.sigmoid (171 against 22 us for 1024 x 64), and
  PPO's update spends a fifth of its time in it. The identity differs from torch.tanh by at most
  2e-7 (float32 rounding). Everything else (acting, evaluation, a saved policy) keeps
  torch.tanh, so rollouts act to the bit as before and only the update's rounding moves:
  benchmarks/behaviour_traces.py --run_steps=128 --tolerance states by how much.
  """

  def forward(self, x):
    if self.training and torch.is_grad_enabled() and x.requires_grad:
      return _SigmoidTanhFunction.apply(x)
    return torch.tanh(x)


ACTIVATIONS = {'tanh': Tanh, 'relu': nn.ReLU, 'elu': nn.ELU}


@dataclasses.dataclass
class NetworkConfig:
  """What defines a policy network; saved with every policy so it can be rebuilt."""
  obs_keys: tuple
  obs_dim: int
  action_dim: int
  hidden: tuple = (256, 256)
  activation: str = 'tanh'
  noise_obs: float = 0.0  # sigma_eps: std of observation noise, in normalised units.
  noise_hidden: float = 0.0  # sigma_gamma: std of noise on each hidden layer's output.
  init_log_std: float = -0.5

  def to_dict(self):
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

  @classmethod
  def from_dict(cls, values):
    values = dict(values)
    # Files written before the selector kept its own head size carry num_choices: 0 here.
    if values.get('num_choices', 0) == 0:
      values.pop('num_choices', None)
    values['obs_keys'] = tuple(values['obs_keys'])
    values['hidden'] = tuple(values['hidden'])
    return cls(**values)


def observation_size(observation_spec, keys):
  return observations.size(observation_spec, keys)


class Normalizer(nn.Module):
  """Running mean and variance of observations (Chan et al.'s parallel update)."""

  def __init__(self, size, clip=10.0):
    super().__init__()
    self.register_buffer('mean', torch.zeros(size, dtype=torch.float64))
    self.register_buffer('var', torch.ones(size, dtype=torch.float64))
    self.register_buffer('count', torch.tensor(1e-4, dtype=torch.float64))
    self.clip = clip

  @torch.no_grad()
  def update(self, batch):
    batch = torch.as_tensor(batch, dtype=torch.float64).reshape(-1, self.mean.shape[0])
    n = batch.shape[0]
    batch_mean, batch_var = batch.mean(0), batch.var(0, unbiased=False)
    delta, total = batch_mean - self.mean, self.count + n
    self.mean += delta * n / total
    self.var.copy_((self.var * self.count + batch_var * n + delta ** 2 * self.count * n / total)
                   / total)
    self.count.copy_(total)

  def forward(self, obs):
    scaled = (obs - self.mean.float()) / torch.sqrt(self.var.float() + 1e-8)
    return torch.clamp(scaled, -self.clip, self.clip)


class NoisyMLP(nn.Module):
  """An MLP whose hidden outputs get Gaussian noise while `self.training` is True."""

  def __init__(self, in_size, hidden, out_size, activation, noise_hidden=0.0, out_gain=1.0):
    super().__init__()
    sizes = (in_size,) + tuple(hidden)
    self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
    self.out = nn.Linear(sizes[-1], out_size)
    self.activation = ACTIVATIONS[activation]()
    self.noise_hidden = noise_hidden
    for layer in self.hidden:  # Orthogonal initialisation, as is standard for PPO.
      nn.init.orthogonal_(layer.weight, np.sqrt(2))
      nn.init.zeros_(layer.bias)
    nn.init.orthogonal_(self.out.weight, out_gain)
    nn.init.zeros_(self.out.bias)

  def forward(self, x):
    for layer in self.hidden:
      x = self.activation(layer(x))
      if self.training and self.noise_hidden > 0:
        x = x + self.noise_hidden * torch.randn_like(x)
    return self.out(x)


class GaussianPolicy(nn.Module):
  """A Gaussian policy with a state-independent log-std; its mean is the deterministic action."""

  def __init__(self, config: NetworkConfig):
    super().__init__()
    self.config = config
    self.normalizer = Normalizer(config.obs_dim)
    self.mean = NoisyMLP(config.obs_dim, config.hidden, config.action_dim, config.activation,
                         config.noise_hidden, out_gain=0.01)
    self.log_std = nn.Parameter(torch.full((config.action_dim,), float(config.init_log_std)))

  def features(self, obs):
    x = self.normalizer(obs)
    if self.training and self.config.noise_obs > 0:
      x = x + self.config.noise_obs * torch.randn_like(x)
    return x

  def distribution(self, obs):
    mean = self.mean(self.features(obs))
    # Unvalidated: the checks of loc and scale cost a tenth of a PPO minibatch, and the scale is
    # exp(log_std), positive by construction.
    return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean),
                                      validate_args=False)

  def forward(self, obs):
    """Returns the deterministic action (the mean)."""
    return self.mean(self.features(obs))

  def sample(self, obs, generator=None):
    """Returns a sampled action and its log-probability, without building a Distribution
    object (which costs more than the network itself on the acting path). The noise comes from
    `generator`, or from torch's global one."""
    mean = self.mean(self.features(obs))
    log_std = self.log_std.expand_as(mean)
    noise = (torch.randn_like(mean) if generator is None else
             torch.randn(mean.shape, generator=generator, dtype=mean.dtype))
    log_prob = (-0.5 * noise.pow(2) - log_std - _HALF_LOG_TWO_PI).sum(-1)
    return mean + noise * log_std.exp(), log_prob


_HALF_LOG_TWO_PI = 0.5 * float(np.log(2 * np.pi))


class ValueNetwork(nn.Module):
  """A state-value function; it reads the policy's normaliser so both see the same inputs.
  `hidden` sizes its layers where they differ from the policy's (a small policy beside a wide
  critic, as Brax trains its Ant); None takes the policy's."""

  def __init__(self, config: NetworkConfig, normalizer: Normalizer, hidden=None):
    super().__init__()
    self.net = NoisyMLP(config.obs_dim, tuple(hidden or config.hidden), 1, config.activation)
    self._normalizer = [normalizer]  # A list, so the normaliser is not saved twice.

  def forward(self, obs):
    return self.net(self._normalizer[0](obs)).squeeze(-1)
