"""Tolerances as `dm_control.utils.rewards.tolerance`, for one state and for a batch alike.

A task's reward is written once, over the quantities it needs: floats for one state (`get_reward`),
arrays with leading batch axes for many (a planner's rollouts, a MuJoCo batch of environments).
`functions(x)` gives the functions to compute on x with: math's for a float, numpy's for an array.
numpy costs about 1 us a call on a float, and dm_control's `tolerance` about 20 us, a fifth of a
whole Ant control step, so one state is computed in float arithmetic.

`make_tolerance` checks its arguments once and returns a `Tolerance`, x -> tolerance(x, ...), with
dm_control's values (tests compare the two) for the sigmoids the locogen tasks use; other sigmoids
defer to dm_control. `linear` and `gaussian` take their bounds and margin at each call, as arrays
too, for a tolerance whose parameters differ from state to state (a joystick command's speed).

A `Tolerance` is an object of a module-level class rather than a closure, so that the tasks that
hold them, and so the environments, pickle.
"""

import math

from dm_control.utils import rewards
import numpy as np


def _where(condition, x, y):
  return x if condition else y


class _Floats:
  """The numpy functions the rewards use, for floats: math's and Python's (same order of NaNs as
  the one-state rewards always had)."""
  exp = staticmethod(math.exp)
  hypot = staticmethod(math.hypot)
  maximum = staticmethod(max)
  minimum = staticmethod(min)
  where = staticmethod(_where)


_FLOATS = _Floats()


def functions(x):
  """The functions (exp, hypot, maximum, minimum, where) to compute on `x` with: math's for a
  float (one state), numpy's for an array (a batch)."""
  return _FLOATS if isinstance(x, float) else np


def _tolerance(x, lower, upper, margin, shape, scale):
  """1 inside [lower, upper]; outside, `shape(functions, d)` of the distance d to the bounds over
  `margin`, times `scale`."""
  if isinstance(x, float):  # One state: float comparisons, 5x faster than numpy's on a float.
    if lower <= x <= upper:
      return 1.0
    return shape(_FLOATS, (lower - x if x < lower else x - upper) / margin * scale)
  x = np.asarray(x, np.float64)
  # dm_control's order of operations, so that results agree to the last bits or so.
  scaled = np.where(x < lower, lower - x, x - upper) / margin * scale
  return np.where((lower <= x) & (x <= upper), 1.0, shape(np, scaled))


# The sigmoids, as functions of the scaled distance outside the bounds.


def _outside(xp, scaled):
  del xp, scaled
  return 0.0


def _gaussian(xp, scaled):
  return xp.exp(-0.5 * scaled * scaled)  # `** 2` would overflow where this gives 0.


def _linear(xp, scaled):
  # From 1 at the bounds to `value_at_margin` at the margin, to 0.
  return xp.where(scaled < 1, 1 - scaled, 0.0)


_GAUSSIAN_SCALES = {}  # By value_at_margin: a joystick's reward asks at every step.


def _gaussian_scale(value_at_margin):
  scale = _GAUSSIAN_SCALES.get(value_at_margin)
  if scale is None:
    scale = _GAUSSIAN_SCALES[value_at_margin] = math.sqrt(-2 * math.log(value_at_margin))
  return scale


def gaussian(x, bounds, margin, value_at_margin=0.1):
  """`tolerance(x, bounds, margin, 'gaussian', value_at_margin)`, unchecked: bounds and margin
  (> 0) may be arrays, broadcast against x."""
  return _tolerance(x, *bounds, margin, _gaussian, _gaussian_scale(value_at_margin))


def linear(x, bounds, margin, value_at_margin=0.0):
  """`tolerance(x, bounds, margin, 'linear', value_at_margin)`, unchecked: bounds and margin
  (> 0) may be arrays, broadcast against x."""
  return _tolerance(x, *bounds, margin, _linear, 1 - value_at_margin)


class Tolerance:
  """`x -> tolerance(x, bounds, margin, sigmoid, value_at_margin)`, x a float or an array.

  Made by `make_tolerance`, which checks the arguments. They are kept as attributes, so a
  tolerance pickles and prints as what it computes.
  """

  __slots__ = ('bounds', 'margin', 'sigmoid', 'value_at_margin', '_arguments')

  def __init__(self, bounds, margin, sigmoid, value_at_margin):
    self.bounds, self.margin = bounds, margin
    self.sigmoid, self.value_at_margin = sigmoid, value_at_margin
    if margin == 0:  # 1 inside the bounds, 0 outside.
      self._arguments = (*bounds, 1.0, _outside, 1.0)
    elif sigmoid == 'gaussian' and 0 < value_at_margin < 1:
      self._arguments = (*bounds, margin, _gaussian, _gaussian_scale(value_at_margin))
    elif sigmoid == 'linear' and 0 <= value_at_margin < 1:
      self._arguments = (*bounds, margin, _linear, 1 - value_at_margin)
    else:
      self._arguments = None

  def __call__(self, x):
    if self._arguments is None:  # Any other sigmoid: dm_control's implementation.
      value = rewards.tolerance(np.asarray(x, np.float64), self.bounds, self.margin, self.sigmoid,
                                self.value_at_margin)
      return float(value) if isinstance(x, float) else value
    lower, upper, margin, shape, scale = self._arguments
    if isinstance(x, float):  # As _tolerance's, inline: one state's reward calls it 3-5 times.
      if lower <= x <= upper:
        return 1.0
      return shape(_FLOATS, (lower - x if x < lower else x - upper) / margin * scale)
    return _tolerance(x, lower, upper, margin, shape, scale)

  def __getstate__(self):
    return self.bounds, self.margin, self.sigmoid, self.value_at_margin

  def __setstate__(self, state):
    self.__init__(*state)

  def __repr__(self):
    return (f'{type(self).__name__}(bounds={self.bounds!r}, margin={self.margin!r}, '
            f'sigmoid={self.sigmoid!r}, value_at_margin={self.value_at_margin!r})')


def make_tolerance(bounds=(0.0, 0.0), margin=0.0, sigmoid='gaussian', value_at_margin=0.1):
  """Returns `x -> tolerance(x, bounds, margin, sigmoid, value_at_margin)`.

  The result is 1 when `bounds[0] <= x <= bounds[1]` and falls off outside over `margin`, as in
  `dm_control.utils.rewards.tolerance`, for a float x (a float) or an array (an array).
  """
  lower, upper = bounds
  if lower > upper:
    raise ValueError('Lower bound must be <= upper bound.')
  if margin < 0:
    raise ValueError('`margin` must be non-negative.')
  tolerance_ = Tolerance((lower, upper), margin, sigmoid, value_at_margin)
  if tolerance_._arguments is None:  # pylint: disable=protected-access
    rewards.tolerance(0.0, bounds, margin, sigmoid, value_at_margin)  # Raises its own errors.
  return tolerance_


def tolerance(x, bounds=(0.0, 0.0), margin=0.0, sigmoid='gaussian', value_at_margin=0.1):
  """`dm_control.utils.rewards.tolerance`, at float speed for a float x."""
  return make_tolerance(bounds, margin, sigmoid, value_at_margin)(x)
