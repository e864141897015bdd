"""agents/learners/on_policy.py: generalized advantages, by hand."""

import numpy as np
import torch

from agents.learners import on_policy


def test_generalized_advantages_by_hand():
  t = lambda *v: torch.tensor(v, dtype=torch.float32)[:, None]
  rewards, values = t(1, 1, 1), t(0, 0, 0)
  # Truncation at the end: the final observation's value (5) is bootstrapped.
  advantages = on_policy.generalized_advantages(
      rewards, values, t(0, 0, 5), t(1, 1, 1), t(0, 0, 1), gamma=0.5, lam=1.0)
  np.testing.assert_allclose(advantages[:, 0], [2.375, 2.75, 3.5])
  # A termination (discount 0) bootstraps nothing.
  advantages = on_policy.generalized_advantages(
      rewards, values, t(0, 0, 5), t(1, 1, 0), t(0, 0, 1), gamma=0.5, lam=1.0)
  np.testing.assert_allclose(advantages[:, 0], [1.75, 1.5, 1.0])
  # An episode boundary after step 0 cuts the trace; lambda = 0 gives one-step TD errors.
  advantages = on_policy.generalized_advantages(
      rewards, t(1, 1, 1), t(2, 2, 2), t(1, 1, 1), t(1, 0, 0), gamma=0.5, lam=0.0)
  np.testing.assert_allclose(advantages[:, 0], [1.0, 1.0, 1.0])


def test_generalized_advantages_cut_the_trace_at_a_mid_batch_boundary():
  # An episode ends at t=1, inside the batch, by its time limit (discount 1); t=2 is the step that
  # only resets (reward 0). gamma = lambda = 0.5, so gamma * lambda = 0.25.
  t = lambda *v: torch.tensor(v, dtype=torch.float32)[:, None]
  rewards, values, next_values = t(1, 1, 0, 1), t(1, 2, 4, 0), t(2, 4, 0, 3)
  next_last = t(0, 1, 0, 0)
  # delta = r + gamma * discount * V(next) - V = [1, 1, -4, 2.5].
  advantages = on_policy.generalized_advantages(
      rewards, values, next_values, t(1, 1, 1, 1), next_last, gamma=0.5, lam=0.5)
  # A3 = 2.5; A2 = -4 + 0.25 * 2.5; A1 = 1, the trace cut (uncut: 0.15625); A0 = 1 + 0.25 * A1.
  np.testing.assert_allclose(advantages[:, 0], [1.25, 1.0, -3.375, 2.5])
  # The same boundary as a fall (discount 0): nothing is bootstrapped from V(next) = 4.
  advantages = on_policy.generalized_advantages(
      rewards, values, next_values, t(1, 0, 1, 1), next_last, gamma=0.5, lam=0.5)
  np.testing.assert_allclose(advantages[:, 0], [0.75, -1.0, -3.375, 2.5])
