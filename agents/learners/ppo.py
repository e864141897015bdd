"""Proximal Policy Optimisation with a clipped surrogate (Schulman et al. 2017).

The loss, per minibatch of valid samples, reads as in the paper:
  ratio      = exp(log pi(a|s) - log pi_old(a|s))
  L_clip     = -mean(min(ratio * A, clip(ratio, 1 - eps, 1 + eps) * A))
  L_value    = 0.5 * mean((V(s) - R)^2)
  L          = L_clip + c_v * L_value - c_e * entropy
with A from GAE(lambda) normalised per minibatch, and R = A + V_old.
"""

import dataclasses
import math

import torch

from agents import networks
from agents.learners import on_policy


_MIN_ADAPTIVE_LR, _MAX_ADAPTIVE_LR = 1e-5, 1e-2


@dataclasses.dataclass
class PPOConfig:
  """PPO's hyperparameters; the defaults train the locogen Ant primitives."""
  # Measured at equal steps (benchmarks/README.md): 4 minibatches at 5e-4 reached 2.05 m/s after
  # 2.5M steps, against 1.41 m/s for 8 minibatches at 3e-4, and ran 20% faster.
  learning_rate: float = 5e-4
  discount: float = 0.99
  gae_lambda: float = 0.95
  clip_epsilon: float = 0.2
  num_epochs: int = 10  # Measured: 1.77 m/s after 2M steps, against 1.09 with 6 epochs.
  num_minibatches: int = 4
  value_cost: float = 0.5
  entropy_cost: float = 0.0
  max_grad_norm: float = 0.5
  # Rewards are in [0, 1] per step, so returns reach ~100 at gamma 0.99; scaling them to ~10
  # keeps the value regression well conditioned.
  reward_scale: float = 0.1
  anneal_learning_rate: bool = True
  # Above 0: the learning rate follows the policy's change instead of a schedule. After each
  # minibatch it is divided by 1.5 where approx_kl passed twice this, and multiplied by 1.5 where
  # it stayed under half of it, within [1e-5, 1e-2] (the rule of PPO's adaptive KL penalty,
  # applied to the step size as legged robots' PPO does). Replaces the annealing.
  target_kl: float = 0.0
  # Above 0: the exploration std never falls below this; after each step, log_std is projected
  # back onto log(min_action_std). Without it, walk_pos_x's std fell from 0.5 to 0.1 in 3M
  # steps; a floor of 0.2 removed the falls of its policy (docs/results.md, "Time to walk").
  min_action_std: float = 0.0
  rollout_length: int = 64  # Steps per environment between updates (x 64 envs: 4096).
  # Fine-tuning: the first this many updates fit the value network alone, on rollouts of the
  # starting policy, which (with its observation statistics) stays as it was. A fresh critic's
  # first advantages are noise that would move a warm-started walker away from its gait.
  value_warmup_updates: int = 0
  # The value network's layers, e.g. (256, 256, 256); empty: the policy's. Written 256x256x256
  # in --learner. The critic only trains, so a wide one costs update time, not policy size.
  value_hidden: tuple = ()


def clipped_surrogate(log_prob, old_log_prob, advantage, clip_epsilon):
  """L_clip = -mean(min(ratio * A, clip(ratio, 1 - eps, 1 + eps) * A)); returns it with the
  ratio and its log, which the KL estimate and the clip fraction read."""
  log_ratio = log_prob - old_log_prob
  ratio = log_ratio.exp()
  clipped = ratio.clamp(1 - clip_epsilon, 1 + clip_epsilon)
  return -torch.min(ratio * advantage, clipped * advantage).mean(), ratio, log_ratio


def value_loss(value, target):
  """L_value = 0.5 * mean((V(s) - R)^2)."""
  return 0.5 * (value - target).pow(2).mean()


def total_loss(policy_loss, value_loss_, entropy, config):
  """L = L_clip + c_v * L_value - c_e * entropy: the entropy bonus lowers the loss."""
  return policy_loss + config.value_cost * value_loss_ - config.entropy_cost * entropy


class PPOLearner(on_policy.OnPolicyLearner):
  """Runs `num_epochs` passes of minibatch PPO over each rollout."""

  def __init__(self, network_config, dataset, config=PPOConfig(), seed=0, total_updates=None,
               make_policy=networks.GaussianPolicy):
    if config.target_kl < 0:
      raise ValueError(f'target_kl must be >= 0, got {config.target_kl!r}.')
    if config.min_action_std < 0:
      raise ValueError(f'min_action_std must be >= 0, got {config.min_action_std!r}.')
    if config.value_warmup_updates < 0:
      raise ValueError(f'value_warmup_updates must be >= 0, got '
                       f'{config.value_warmup_updates!r}.')
    super().__init__(network_config, dataset, config.learning_rate, config.discount,
                     config.gae_lambda, seed, config.reward_scale,
                     total_updates if config.anneal_learning_rate and not config.target_kl
                     else None, make_policy, value_hidden=config.value_hidden)
    self.config = config

  def step(self, rollout=None):
    """One update on `rollout`, taken from the dataset by the caller (agent.OverlappingAgent);
    None reads the dataset's and empties it."""
    config = self.config
    samples = self._prepare(rollout)
    n = samples['action'].shape[0]
    warming_up = self.num_updates < config.value_warmup_updates
    learning_rate = self._anneal_learning_rate()
    self.policy.train()
    sums = {'policy_loss': 0.0, 'value_loss': 0.0, 'entropy': 0.0, 'approx_kl': 0.0,
            'clip_fraction': 0.0, 'policy_grad_norm': 0.0}
    count = 0
    for _ in range(config.num_epochs):
      for index in torch.randperm(n).tensor_split(config.num_minibatches):
        obs, action = samples['observation'][index], samples['action'][index]
        advantage = samples['advantage'][index]
        advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)

        distribution = self.policy.distribution(obs)
        policy_loss, ratio, log_ratio = clipped_surrogate(
            distribution.log_prob(action).sum(-1), samples['log_prob'][index], advantage,
            config.clip_epsilon)
        critic_loss = value_loss(self.value(obs), samples['return'][index])
        entropy = distribution.entropy().sum(-1).mean()
        if warming_up:
          loss = config.value_cost * critic_loss
        else:
          loss = total_loss(policy_loss, critic_loss, entropy, config)
        policy_norm, _ = self._clip_and_step(loss, config.max_grad_norm)
        if config.min_action_std:
          with torch.no_grad():
            self.policy.log_std.clamp_(min=math.log(config.min_action_std))

        with torch.no_grad():  # The "k3" estimator of KL(old || new), as in CleanRL.
          approx_kl = float(((ratio - 1) - log_ratio).mean())
          sums['clip_fraction'] += float(((ratio - 1).abs() > config.clip_epsilon).float().mean())
        sums['approx_kl'] += approx_kl
        if config.target_kl and not warming_up:  # A still policy's KL of 0 says nothing.
          self._adapt_learning_rate(approx_kl)
        sums['policy_loss'] += policy_loss.item()
        sums['value_loss'] += critic_loss.item()
        sums['entropy'] += entropy.item()
        sums['policy_grad_norm'] += policy_norm
        count += 1
    metrics = {k: v / count for k, v in sums.items()}
    if config.target_kl:
      learning_rate = self.optimizer.param_groups[0]['lr']
    metrics.update(batch_size=n, learning_rate=learning_rate, value_warmup=float(warming_up))
    return self._finish(samples, metrics, update_normalizer=not warming_up)

  def _adapt_learning_rate(self, approx_kl):
    """Steps the learning rate towards the one whose updates move the policy by target_kl."""
    learning_rate = self.optimizer.param_groups[0]['lr']
    if approx_kl > 2 * self.config.target_kl:
      learning_rate = max(_MIN_ADAPTIVE_LR, learning_rate / 1.5)
    elif approx_kl < self.config.target_kl / 2:
      learning_rate = min(_MAX_ADAPTIVE_LR, learning_rate * 1.5)
    for group in self.optimizer.param_groups:
      group['lr'] = learning_rate
