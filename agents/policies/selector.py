"""The 'selector' kind: a policy over the frozen primitives, and its file.

Every `act_every` control steps the policy chooses "do nothing" or one of the K primitives, and a
scale in [0, 1] on that primitive's action (`primitives.compose`). Its action is hybrid: a
categorical choice and a Gaussian scale, with joint log-probabilities. It observes the goto
observation plus the command in the world frame, the frame its primitives walk in. The file holds
the network and references to the primitive files it selects among; `--agent=selector` trains it.
"""

import numpy as np
import torch
from torch import nn

from agents import networks
from agents.envs import observations
from agents.policies import building
from agents.policies import file_format
from agents.policies import kinds
from agents.policies import primitives
from agents.policies.fields import field, is_count, is_dict
from agents.utils import checkpointing

KIND = 'selector'


class HybridDistribution:
  """A categorical choice and an independent Gaussian scale; the action is [choice, scale].

  `log_prob` and `entropy` return one column per part, so the learners' `.sum(-1)` gives the
  joint log-probability and entropy, as for a diagonal Gaussian.
  """

  def __init__(self, logits, scale_mean, scale_std):
    self.choice = torch.distributions.Categorical(logits=logits)
    self.scale = torch.distributions.Normal(scale_mean, scale_std)

  def log_prob(self, action):
    return torch.stack([self.choice.log_prob(action[..., 0].long()),
                        self.scale.log_prob(action[..., 1])], -1)

  def entropy(self):
    return torch.stack([self.choice.entropy(), self.scale.entropy()], -1)

  def sample(self):
    return torch.stack([self.choice.sample().to(self.scale.loc.dtype), self.scale.sample()], -1)


class HybridPolicy(nn.Module):
  """A policy over `num_choices` discrete options, each with a continuous scale.

  One MLP gives the choice logits and the scale's mean; the scale's std is state-independent.
  The scale's mean starts at `_INITIAL_SCALE`, so a chosen primitive starts out near full strength.
  The deterministic action is the most likely choice with the mean scale.
  """

  _INITIAL_SCALE = 0.8

  def __init__(self, config, num_choices):
    super().__init__()
    if config.action_dim != 2 or num_choices < 2:
      raise ValueError(f'A hybrid policy needs action_dim 2 and num_choices >= 2, got '
                       f'{config.action_dim} and {num_choices}.')
    self.config = config
    self.num_choices = num_choices
    self.normalizer = networks.Normalizer(config.obs_dim)
    self.mean = networks.NoisyMLP(config.obs_dim, config.hidden, num_choices + 1,
                                  config.activation, config.noise_hidden, out_gain=0.01)
    self.log_std = nn.Parameter(torch.full((1,), float(config.init_log_std)))

  features = networks.GaussianPolicy.features

  def _heads(self, obs):
    out = self.mean(self.features(obs))
    return out[..., :-1], out[..., -1] + self._INITIAL_SCALE

  def distribution(self, obs):
    logits, scale = self._heads(obs)
    return HybridDistribution(logits, scale, self.log_std.exp().expand_as(scale))

  def forward(self, obs):
    logits, scale = self._heads(obs)
    return torch.stack([logits.argmax(-1).to(scale.dtype), scale], -1)

  def sample(self, obs):
    distribution = self.distribution(obs)
    action = distribution.sample()
    return action, distribution.log_prob(action).sum(-1)


class SelectorFunction:
  """A trained selector: every `act_every` steps it picks a primitive (or nothing) and a scale."""

  def __init__(self, policy, stacked, act_every, metadata):
    self.policy = policy.eval()
    self.primitives = stacked  # StackedPrimitives.
    self.act_every = act_every
    self.metadata = metadata
    self._steps, self._action = 0, None

  @torch.no_grad()
  def select(self, observation):
    """The [choice, scale] selector action for one observation."""
    observation = observations.with_world_command(observation)
    flat = torch.from_numpy(observations.flatten(observation, self.policy.config.obs_keys))
    return self.policy(flat).numpy().astype(np.float64)

  def __call__(self, time_step):
    if time_step.first() or self._action is None or self._steps % self.act_every == 0:
      self._action, self._steps = self.select(time_step.observation), 0
    self._steps += 1
    return primitives.compose(self.primitives.actions(time_step.observation), self._action)


def save(path, policy, primitive_paths, act_every, metadata=None):
  """Writes a trained HybridPolicy and references to the primitive files it selects among."""
  # num_choices sits in the network config, where files of this kind have always kept it.
  file_format.save(path, KIND, network_config=dict(policy.config.to_dict(),
                                                   num_choices=policy.num_choices),
                   state_dict=policy.state_dict(), act_every=int(act_every),
                   primitives=file_format.references(path, primitive_paths),
                   metadata=dict(metadata or {}))


def load(path, state):
  network_config = dict(field(path, state, 'network_config', is_dict,
                              'a dict of the network\'s settings'))
  num_choices = field(path, network_config, 'num_choices', lambda v: is_count(v) and v >= 2,
                      'an int >= 2: do nothing and the primitives', where='network_config.')
  del network_config['num_choices']
  act_every = field(path, state, 'act_every', is_count, 'an int >= 1 (control steps per choice)')
  metadata = field(path, state, 'metadata', is_dict, 'a dict', default={})
  referenced = field(path, state, 'primitives', lambda v: isinstance(v, list) and v,
                     'a non-empty list of references')
  policy = building.build(path, dict(state, network_config=network_config), HybridPolicy,
                          num_choices=num_choices)
  try:
    stacked = primitives.StackedPrimitives.from_policies(
        file_format.load_references(path, referenced))
  except ValueError as e:
    if isinstance(e, checkpointing.CheckpointError):
      raise
    raise checkpointing.CheckpointError(f'{path!r} has invalid primitives: {e}') from None
  if len(stacked) + 1 != num_choices:
    raise checkpointing.CheckpointError(
        f'{path!r}: network_config.num_choices is {num_choices}, but it references '
        f'{len(stacked)} primitives (num_choices must be that plus one).')
  return SelectorFunction(policy, stacked, act_every, metadata)


kinds.register(KIND, load)
