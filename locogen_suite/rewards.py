"""Fast scalar versions of `dm_control.utils.rewards.tolerance`.

dm_control's `tolerance` is written for arrays and costs about 20 us per scalar call, a fifth of a
whole Ant control step. `make_tolerance` checks its arguments once and returns a plain-float
function of x with the same values (tests compare the two) for the sigmoids the locogen tasks
use; other sigmoids defer to dm_control. Each returned function also carries `.batch`, the same
tolerance over numpy arrays, so that a planner can score batches of rollout states with exactly
the parameters a task's scalar reward uses.
"""

import math

from dm_control.utils import rewards
import numpy as np


def make_tolerance(bounds=(0.0, 0.0), margin=0.0, sigmoid='gaussian', value_at_margin=0.1):
  """Returns `x -> tolerance(x, bounds, margin, sigmoid, value_at_margin)` for scalar x.

  The result is 1 when `bounds[0] <= x <= bounds[1]` and falls off outside over `margin`, as in
  `dm_control.utils.rewards.tolerance`. Its `.batch` attribute is the same function over arrays.
  """
  scalar = _make_scalar_tolerance(bounds, margin, sigmoid, value_at_margin)
  scalar.batch = _make_batch_tolerance(bounds, margin, sigmoid, value_at_margin)
  return scalar


def _make_scalar_tolerance(bounds, margin, sigmoid, value_at_margin):
  lower, upper = bounds
  if lower > upper:
    raise ValueError('Lower bound must be <= upper bound.')
  if margin < 0:
    raise ValueError('`margin` must be non-negative.')
  if margin == 0:
    return lambda x: 1.0 if lower <= x <= upper else 0.0
  if sigmoid == 'gaussian' and 0 < value_at_margin < 1:
    # The same order of operations as dm_control, so results agree to the last bits or so.
    scale = math.sqrt(-2 * math.log(value_at_margin))

    def gaussian(x):
      if lower <= x <= upper:
        return 1.0
      scaled = (lower - x if x < lower else x - upper) / margin * scale
      return math.exp(-0.5 * scaled * scaled)  # `** 2` would overflow where this gives 0.
    return gaussian
  if sigmoid == 'linear' and 0 <= value_at_margin < 1:
    scale = 1 - value_at_margin

    def linear(x):
      if lower <= x <= upper:
        return 1.0
      scaled = (lower - x if x < lower else x - upper) / margin * scale
      return 1 - scaled if scaled < 1 else 0.0
    return linear
  # Anything else: dm_control's implementation, which also raises its own errors.
  rewards.tolerance(0.0, bounds, margin, sigmoid, value_at_margin)
  return lambda x: float(rewards.tolerance(x, bounds, margin, sigmoid, value_at_margin))


def _make_batch_tolerance(bounds, margin, sigmoid, value_at_margin):
  """The array version of `_make_scalar_tolerance`, with the same operations in the same order."""
  lower, upper = bounds
  if margin == 0:
    return lambda x: np.where((lower <= x) & (x <= upper), 1.0, 0.0)
  if sigmoid == 'gaussian' and 0 < value_at_margin < 1:
    scale = math.sqrt(-2 * math.log(value_at_margin))

    def gaussian(x):
      x = np.asarray(x, np.float64)
      scaled = np.where(x < lower, lower - x, x - upper) / margin * scale
      return np.where((lower <= x) & (x <= upper), 1.0, np.exp(-0.5 * scaled * scaled))
    return gaussian
  if sigmoid == 'linear' and 0 <= value_at_margin < 1:
    scale = 1 - value_at_margin

    def linear(x):
      x = np.asarray(x, np.float64)
      scaled = np.where(x < lower, lower - x, x - upper) / margin * scale
      return np.where((lower <= x) & (x <= upper), 1.0, np.where(scaled < 1, 1 - scaled, 0.0))
    return linear
  return lambda x: rewards.tolerance(np.asarray(x, np.float64), bounds, margin, sigmoid,
                                     value_at_margin)


def tolerance(x, bounds=(0.0, 0.0), margin=0.0, sigmoid='gaussian', value_at_margin=0.1):
  """`dm_control.utils.rewards.tolerance` for a scalar x."""
  return make_tolerance(bounds, margin, sigmoid, value_at_margin)(x)
