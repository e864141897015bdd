"""Supervised regression of a policy's deterministic action onto target actions.

Block-alternate training fits its general policy to the primitives' actions with it, and
distillation fits a network to the planner's. During the fit the policy is in training mode,
so the noise injection its config asks for (Mordatch et al. 2015) is on.
"""

import torch


def regress(policy, inputs, targets, epochs, batch_size, learning_rate, seed=0,
            update_normalizer=True, clipped=False):
  """Fits `policy`'s mean to `targets` by minibatch MSE; returns the last epoch's mean loss.

  The observation normaliser first takes in `inputs`, so the policy sees them as it will when
  it acts; `update_normalizer=False` keeps it, as a fine-tuned network needs: its weights were
  learnt on the old scaling. With `clipped`, the error is that of the action the policy takes,
  its mean clipped to [-1, 1], with the gradient passed straight through the clip: a network
  trained by RL often has means far beyond the range (where any of them acts the same), and a
  plain MSE would spend the fit pulling them in.
  """
  inputs, targets = torch.as_tensor(inputs), torch.as_tensor(targets)
  if update_normalizer:
    policy.normalizer.update(inputs)
  optimizer = torch.optim.Adam(policy.mean.parameters(), lr=learning_rate)
  generator = torch.Generator().manual_seed(seed)
  policy.train()
  loss_sum, batches = 0.0, 0  # No epochs: nothing fitted, a loss of 0.
  for _ in range(epochs):
    loss_sum, batches = 0.0, 0
    for index in torch.randperm(len(inputs), generator=generator).split(batch_size):
      mean = policy(inputs[index])
      if clipped:
        mean = mean + (mean.clamp(-1.0, 1.0) - mean).detach()
      loss = (mean - targets[index]).pow(2).sum(-1).mean()
      optimizer.zero_grad()
      loss.backward()
      optimizer.step()
      loss_sum, batches = loss_sum + loss.item(), batches + 1
  policy.eval()
  return loss_sum / max(batches, 1)
