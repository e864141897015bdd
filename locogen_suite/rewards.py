"""A scalar fast path for `dm_control.utils.rewards.tolerance`.

dm_control's `tolerance` is written for arrays and costs about 20 us per scalar call, which is a
fifth of a whole Ant control step. This returns the same values (tests compare the two) for the
sigmoids the locogen tasks use, with plain float arithmetic, and defers to dm_control otherwise.
"""

import math

from dm_control.utils import rewards


def tolerance(x, bounds=(0.0, 0.0), margin=0.0, sigmoid='gaussian', value_at_margin=0.1):
  """Returns 1 when `bounds[0] <= x <= bounds[1]`, falling off outside over `margin`.

  Arguments mean what they mean in `dm_control.utils.rewards.tolerance`; `x` must be a scalar.
  """
  fast = ((sigmoid == 'gaussian' and 0 < value_at_margin < 1) or
          (sigmoid == 'linear' and 0 <= value_at_margin < 1))
  if not fast or margin < 0:
    # dm_control raises the right errors for the cases we do not handle.
    return rewards.tolerance(x, bounds, margin, sigmoid, value_at_margin)
  lower, upper = bounds
  if lower > upper:
    raise ValueError('Lower bound must be <= upper bound.')
  if lower <= x <= upper:
    return 1.0
  if margin == 0:
    return 0.0
  distance = (lower - x if x < lower else x - upper) / margin
  if sigmoid == 'gaussian':
    scale = math.sqrt(-2 * math.log(value_at_margin))
    scaled = distance * scale
    return math.exp(-0.5 * scaled * scaled)  # `** 2` would overflow where this gives 0.
  scaled = distance * (1 - value_at_margin)
  return 1 - scaled if abs(scaled) < 1 else 0.0
