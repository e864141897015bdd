"""Fast scalar versions of `dm_control.utils.rewards.tolerance`.

dm_control's `tolerance` is written for arrays and costs about 20 us per scalar call, a fifth of a
whole Ant control step. `make_tolerance` checks its arguments once and returns a `Tolerance`, a
plain-float function of x with the same values (tests compare the two) for the sigmoids the
locogen tasks use; other sigmoids defer to dm_control. Each one also has `.batch`, the same
tolerance over numpy arrays, so that a planner can score batches of rollout states with exactly
the parameters a task's scalar reward uses.

A `Tolerance` is an object of a module-level class rather than a closure, so that the tasks that
hold them, and so the environments, pickle.
"""

import math

from dm_control.utils import rewards
import numpy as np


class Tolerance:
  """`x -> tolerance(x, bounds, margin, sigmoid, value_at_margin)`; `batch(x)` for arrays.

  Made by `make_tolerance`, which picks the subclass for the sigmoid. The arguments are kept as
  attributes, so a tolerance pickles and prints as what it computes.
  """

  __slots__ = ('bounds', 'margin', 'sigmoid', 'value_at_margin', '_lower', '_upper')

  def __init__(self, bounds, margin, sigmoid, value_at_margin):
    self.bounds, self.margin = bounds, margin
    self.sigmoid, self.value_at_margin = sigmoid, value_at_margin
    self._lower, self._upper = bounds

  def __call__(self, x):
    raise NotImplementedError

  def batch(self, x):
    raise NotImplementedError

  def __getstate__(self):
    return self.bounds, self.margin, self.sigmoid, self.value_at_margin

  def __setstate__(self, state):
    self.__init__(*state)

  def __repr__(self):
    return (f'{type(self).__name__}(bounds={self.bounds!r}, margin={self.margin!r}, '
            f'sigmoid={self.sigmoid!r}, value_at_margin={self.value_at_margin!r})')


class _Interval(Tolerance):
  """margin == 0: 1 inside the bounds, 0 outside."""

  __slots__ = ()

  def __call__(self, x):
    return 1.0 if self._lower <= x <= self._upper else 0.0

  def batch(self, x):
    return np.where((self._lower <= x) & (x <= self._upper), 1.0, 0.0)


class _Gaussian(Tolerance):
  """The gaussian sigmoid, with the same order of operations as dm_control, so that results agree
  to the last bits or so."""

  __slots__ = ('_scale',)

  def __init__(self, bounds, margin, sigmoid, value_at_margin):
    super().__init__(bounds, margin, sigmoid, value_at_margin)
    self._scale = math.sqrt(-2 * math.log(value_at_margin))

  def __call__(self, x):
    lower, upper = self._lower, self._upper
    if lower <= x <= upper:
      return 1.0
    scaled = (lower - x if x < lower else x - upper) / self.margin * self._scale
    return math.exp(-0.5 * scaled * scaled)  # `** 2` would overflow where this gives 0.

  def batch(self, x):
    lower, upper = self._lower, self._upper
    x = np.asarray(x, np.float64)
    scaled = np.where(x < lower, lower - x, x - upper) / self.margin * self._scale
    return np.where((lower <= x) & (x <= upper), 1.0, np.exp(-0.5 * scaled * scaled))


class _Linear(Tolerance):
  """The linear sigmoid: falls from 1 at the bounds to `value_at_margin` at the margin, to 0."""

  __slots__ = ('_scale',)

  def __init__(self, bounds, margin, sigmoid, value_at_margin):
    super().__init__(bounds, margin, sigmoid, value_at_margin)
    self._scale = 1 - value_at_margin

  def __call__(self, x):
    lower, upper = self._lower, self._upper
    if lower <= x <= upper:
      return 1.0
    scaled = (lower - x if x < lower else x - upper) / self.margin * self._scale
    return 1 - scaled if scaled < 1 else 0.0

  def batch(self, x):
    lower, upper = self._lower, self._upper
    x = np.asarray(x, np.float64)
    scaled = np.where(x < lower, lower - x, x - upper) / self.margin * self._scale
    return np.where((lower <= x) & (x <= upper), 1.0, np.where(scaled < 1, 1 - scaled, 0.0))


class _DmControl(Tolerance):
  """Any other sigmoid: dm_control's own implementation."""

  __slots__ = ()

  def __call__(self, x):
    return float(rewards.tolerance(x, self.bounds, self.margin, self.sigmoid,
                                   self.value_at_margin))

  def batch(self, x):
    return rewards.tolerance(np.asarray(x, np.float64), self.bounds, self.margin, self.sigmoid,
                             self.value_at_margin)


def make_tolerance(bounds=(0.0, 0.0), margin=0.0, sigmoid='gaussian', value_at_margin=0.1):
  """Returns `x -> tolerance(x, bounds, margin, sigmoid, value_at_margin)` for scalar x.

  The result is 1 when `bounds[0] <= x <= bounds[1]` and falls off outside over `margin`, as in
  `dm_control.utils.rewards.tolerance`. Its `.batch` method is the same function over arrays.
  """
  lower, upper = bounds
  if lower > upper:
    raise ValueError('Lower bound must be <= upper bound.')
  if margin < 0:
    raise ValueError('`margin` must be non-negative.')
  arguments = (lower, upper), margin, sigmoid, value_at_margin
  if margin == 0:
    return _Interval(*arguments)
  if sigmoid == 'gaussian' and 0 < value_at_margin < 1:
    return _Gaussian(*arguments)
  if sigmoid == 'linear' and 0 <= value_at_margin < 1:
    return _Linear(*arguments)
  # Anything else: dm_control's implementation, which also raises its own errors.
  rewards.tolerance(0.0, bounds, margin, sigmoid, value_at_margin)
  return _DmControl(*arguments)


def batch_tolerance(x, bounds=(0.0, 0.0), margin=1.0, sigmoid='gaussian', value_at_margin=0.1):
  """`make_tolerance(...).batch(x)` with bounds and margins that are arrays, broadcast against x.

  It scores states of several episodes at once, each with its own parameters (such as the speed
  a joystick command sets). The margins must be positive; the sigmoid is gaussian or linear.
  """
  lower, upper = np.asarray(bounds[0], np.float64), np.asarray(bounds[1], np.float64)
  margin = np.asarray(margin, np.float64)
  if np.any(lower > upper):
    raise ValueError('Lower bound must be <= upper bound.')
  if not np.all(margin > 0):
    raise ValueError('`margin` must be positive.')
  if sigmoid == 'gaussian' and 0 < value_at_margin < 1:
    kind = _Gaussian
  elif sigmoid == 'linear' and 0 <= value_at_margin < 1:
    kind = _Linear
  else:
    raise ValueError(f'batch_tolerance takes a gaussian or linear sigmoid, with value_at_margin '
                     f'in (0, 1) or [0, 1); got {sigmoid!r}, {value_at_margin!r}.')
  return kind((lower, upper), margin, sigmoid, value_at_margin).batch(x)


def tolerance(x, bounds=(0.0, 0.0), margin=0.0, sigmoid='gaussian', value_at_margin=0.1):
  """`dm_control.utils.rewards.tolerance` for a scalar x."""
  return make_tolerance(bounds, margin, sigmoid, value_at_margin)(x)
