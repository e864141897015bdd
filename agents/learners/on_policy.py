"""What the on-policy learners (PPO, REINFORCE) share: rollout tensors, advantages, state."""

import numpy as np
import torch
from torch import nn

from agents import core
from agents import networks
from agents.envs import observations


def generalized_advantages(rewards, values, next_values, discounts, next_last, gamma, lam):
  """GAE(lambda) over [time, batch] tensors (Schulman et al. 2016).

  `discounts` is the environment's discount (0 after a fall), so a fall bootstraps nothing; a
  time-limit LAST has discount 1 and bootstraps from the final observation's value. `next_last`
  stops the trace at the episode boundary either way. lambda = 1 gives Monte Carlo returns.
  """
  advantages = torch.zeros_like(rewards)
  running = torch.zeros_like(rewards[0])
  for t in reversed(range(rewards.shape[0])):
    delta = rewards[t] + gamma * discounts[t] * next_values[t] - values[t]
    running = delta + gamma * lam * discounts[t] * (1 - next_last[t]) * running
    advantages[t] = running
  return advantages


def explained_variance(predicted, target):
  variance = target.var()
  return float(1 - (target - predicted).var() / variance) if variance > 0 else float('nan')


class OnPolicyLearner(core.Learner):
  """Holds a policy, a value network and their optimiser; reads rollouts from `dataset`.

  `make_policy(network_config)` builds the policy module: any module with a `normalizer`,
  `distribution(obs)` and `sample(obs)`, such as `networks.GaussianPolicy` (the default).
  """

  def __init__(self, network_config, dataset, learning_rate, discount, gae_lambda, seed=0,
               reward_scale=1.0, total_updates=None, make_policy=networks.GaussianPolicy,
               value_hidden=None):
    torch.manual_seed(seed)
    self.network_config = network_config
    self.policy = make_policy(network_config)
    self.value = networks.ValueNetwork(network_config, self.policy.normalizer, value_hidden)
    self._value_hidden = tuple(value_hidden or network_config.hidden)
    # The fused kernel: the same update to rounding, in 11% less CPU time per PPO update than
    # the loop over parameters that is CPU's default (benchmarks/README.md, ppo_throughput.py).
    self.optimizer = torch.optim.Adam(
        list(self.policy.parameters()) + list(self.value.parameters()), lr=learning_rate, eps=1e-5,
        fused=True)
    self._dataset = dataset
    self._discount, self._lambda = discount, gae_lambda
    self._reward_scale = reward_scale
    self._learning_rate, self._total_updates = learning_rate, total_updates
    self.num_updates = 0

  def _anneal_learning_rate(self):
    """Decays the learning rate linearly to 0 over `total_updates`, when that is given."""
    if self._total_updates:
      fraction = max(0.0, 1.0 - self.num_updates / self._total_updates)
      for group in self.optimizer.param_groups:
        group['lr'] = self._learning_rate * fraction
    return self.optimizer.param_groups[0]['lr']

  def _prepare(self, rollout=None):
    """Flat valid samples of `rollout` (None: the dataset's, which is emptied), with advantages
    and returns."""
    if rollout is None:
      rollout = self._dataset.rollout()
      self._dataset.reset()
    data = rollout
    as_tensor = lambda k: torch.from_numpy(np.asarray(data[k]))
    obs, valid = as_tensor('observation'), as_tensor('valid')
    bootstrap = torch.from_numpy(observations.flatten(
        data['bootstrap_observation'], self.network_config.obs_keys))
    with torch.no_grad():
      values = self.value(obs)
      next_values = torch.cat([values[1:], self.value(bootstrap)[None]])
    advantages = generalized_advantages(
        as_tensor('reward') * self._reward_scale, values, next_values, as_tensor('discount'), as_tensor('next_last'),
        self._discount, self._lambda)
    keep = valid.reshape(-1) > 0
    flat = lambda x: x.reshape((-1,) + x.shape[2:])[keep]
    samples = {'observation': flat(obs), 'action': flat(as_tensor('action')),
               'log_prob': flat(as_tensor('log_prob')), 'advantage': flat(advantages),
               'return': flat(advantages + values), 'value': flat(values)}
    return samples

  def _clip_and_step(self, loss, max_grad_norm):
    """One optimiser step; each network's gradient is clipped on its own, so the value loss's
    scale does not shrink the policy's step."""
    self.optimizer.zero_grad()
    loss.backward()
    norms = [nn.utils.clip_grad_norm_(net.parameters(), max_grad_norm)
             for net in (self.policy, self.value)]
    self.optimizer.step()
    return [float(n) for n in norms]

  def _finish(self, samples, metrics, update_normalizer=True):
    # Statistics are updated after the update, so old and new log-probs used the same ones.
    if update_normalizer:
      self.policy.normalizer.update(samples['observation'])
    self.num_updates += 1
    with torch.no_grad():
      metrics['explained_variance'] = explained_variance(
          self.value(samples['observation']), samples['return'])
    metrics['action_std'] = self.policy.log_std.exp().mean().item()
    metrics['learner_updates'] = self.num_updates
    return metrics

  def get_variables(self, names):
    available = {'policy': self.policy.state_dict, 'value': self.value.state_dict}
    return [available[name]() for name in names]

  def save(self):
    return {'policy': self.policy.state_dict(), 'value': self.value.state_dict(),
            'optimizer': self.optimizer.state_dict(), 'num_updates': self.num_updates,
            'network_config': self.network_config.to_dict(),
            'value_hidden': list(self._value_hidden)}

  def restore(self, state):
    saved = networks.NetworkConfig.from_dict(state['network_config'])
    if saved != self.network_config:
      raise ValueError(f'Checkpoint was made for network {saved}, not {self.network_config}.')
    value_hidden = tuple(state.get('value_hidden', saved.hidden))  # Older files: the policy's.
    if value_hidden != self._value_hidden:
      raise ValueError(f'Checkpoint was made with value layers {list(value_hidden)}, not '
                       f'{list(self._value_hidden)}.')
    self.policy.load_state_dict(state['policy'])
    self.value.load_state_dict(state['value'])
    self.optimizer.load_state_dict(state['optimizer'])
    self.num_updates = int(state['num_updates'])
