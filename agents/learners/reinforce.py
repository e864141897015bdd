"""REINFORCE with a learned value baseline: the method of the original study.

Per batch, the policy takes one gradient step on
  L_pi = -mean(log pi(a|s) * A),   A = normalise(G - V(s)),
where G is the discounted Monte Carlo return (bootstrapped only at time-limit truncation), and the
value network then regresses onto G for a few epochs.
"""

import dataclasses

import torch

from agents import networks
from agents.learners import on_policy


@dataclasses.dataclass
class ReinforceConfig:
  """The original study's settings: 50,000-step batches, gamma 0.9, lr 3e-2 (3x32 ReLU nets)."""
  learning_rate: float = 3e-2
  discount: float = 0.9
  value_epochs: int = 5
  value_minibatches: int = 10
  max_grad_norm: float = 1.0
  batch_size: int = 50_000  # Environment steps per update, over all environments.


def policy_gradient_loss(log_prob, advantage):
  """L_pi = -mean(log pi(a|s) * A), with A normalised to mean 0 and std 1 over the batch."""
  advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
  return -(log_prob * advantage).mean()


class ReinforceLearner(on_policy.OnPolicyLearner):

  def __init__(self, network_config, dataset, config=ReinforceConfig(), seed=0,
               make_policy=networks.GaussianPolicy):
    # lambda = 1: advantages are Monte Carlo returns minus the baseline.
    super().__init__(network_config, dataset, config.learning_rate, config.discount, 1.0, seed,
                     make_policy=make_policy)
    self.config = config

  def step(self, rollout=None):
    """One update on `rollout` (agent.OverlappingAgent takes it); None: the dataset's."""
    samples = self._prepare(rollout)
    self.policy.train()
    log_prob = self.policy.distribution(samples['observation']).log_prob(
        samples['action']).sum(-1)
    policy_loss = policy_gradient_loss(log_prob, samples['advantage'])
    policy_norm, _ = self._clip_and_step(policy_loss, self.config.max_grad_norm)

    n = samples['action'].shape[0]
    value_loss = torch.zeros(())
    for _ in range(self.config.value_epochs):
      for index in torch.randperm(n).tensor_split(self.config.value_minibatches):
        value_loss = 0.5 * (self.value(samples['observation'][index])
                            - samples['return'][index]).pow(2).mean()
        self._clip_and_step(value_loss, self.config.max_grad_norm)
    return self._finish(samples, {'policy_loss': policy_loss.item(),
                                  'value_loss': value_loss.item(),
                                  'policy_grad_norm': policy_norm, 'batch_size': n})
