"""locogen_suite/rewards.py: the scalar tolerance equals dm_control's, the batched one the
scalar."""

import math

from dm_control.utils import rewards as dm_rewards
import numpy as np
import pytest

from locogen_suite import rewards

_UPRIGHT_COS = math.cos(math.radians(30))
_XS = (-np.inf, -12.0, -3.0, -1.0, -0.5, -1e-9, 0.0, 1e-9, 0.25, 0.5, 0.866, 1.0, 1.5, 2.0, 3.7,
       11.0, np.inf, np.nan)
_BOUNDS = ((0.0, 0.0), (-1.0, 1.0), (0.5, 0.5), (0.0, np.inf), (-np.inf, 0.0), (-np.inf, np.inf),
           (1.0, 2.0), (_UPRIGHT_COS, np.inf), (1.5, np.inf))
_MARGINS = (0.0, 1e-3, 0.5, 1.0, 1 + _UPRIGHT_COS, 1.5, 10.0, np.inf)


def _outcome(function, *args):
  try:
    with np.errstate(all='ignore'):
      return function(*args)
  except ValueError as error:
    return error


@pytest.mark.parametrize('value_at_margin', [0.0, 1e-6, 0.1, 0.5, 0.9, 0.999, 1.0, -0.1])
@pytest.mark.parametrize('sigmoid', ['gaussian', 'linear', 'hyperbolic', 'long_tail'])
def test_scalar_tolerance_equals_dm_control(sigmoid, value_at_margin):
  for x in _XS:
    for bounds in _BOUNDS:
      for margin in _MARGINS:
        _assert_same_tolerance(x, bounds, margin, sigmoid, value_at_margin)


@pytest.mark.parametrize('sigmoid, value_at_margin', [('gaussian', 0.1), ('linear', 0.0)])
def test_scalar_tolerance_equals_dm_control_far_outside(sigmoid, value_at_margin):
  # dm_control gives 0 however far out x is; (distance * scale) ** 2 must not overflow.
  for x in (1e155, -1e155, 1e200, -1e300):
    for bounds in ((0.0, 0.0), (0.0, np.inf), (-np.inf, 0.0)):
      for margin in (1e-3, 0.5, 1.0):
        _assert_same_tolerance(x, bounds, margin, sigmoid, value_at_margin)


def _assert_same_tolerance(*args):
  expected = _outcome(dm_rewards.tolerance, *args)
  actual = _outcome(rewards.tolerance, *args)
  if isinstance(expected, ValueError):
    assert isinstance(actual, ValueError), args
  elif math.isnan(expected):
    assert math.isnan(actual), args
  else:
    # Not bit for bit: numpy's and libm's exp and log may differ in the last place.
    assert actual == pytest.approx(expected, rel=1e-12, abs=1e-300), args
    assert isinstance(actual, float), args


@pytest.mark.parametrize('sigmoid, value_at_margin', [('gaussian', 0.1), ('linear', 0.0)])
def test_scalar_tolerance_still_refuses_bad_arguments(sigmoid, value_at_margin):
  with pytest.raises(ValueError, match='Lower bound'):
    rewards.tolerance(0.5, bounds=(1.0, 0.0), margin=1.0, sigmoid=sigmoid,
                      value_at_margin=value_at_margin)
  with pytest.raises(ValueError, match='Lower bound'):
    rewards.tolerance(0.5, bounds=(1.0, 0.0), sigmoid=sigmoid, value_at_margin=value_at_margin)
  with pytest.raises(ValueError, match='margin'):
    rewards.tolerance(0.5, bounds=(0.0, 0.0), margin=-1.0, sigmoid=sigmoid,
                      value_at_margin=value_at_margin)
  with pytest.raises(ValueError, match='Unknown sigmoid'):
    rewards.tolerance(0.5, bounds=(0.0, 0.0), margin=1.0, sigmoid='gausian')


def test_batch_tolerance_equals_scalar():
  from locogen_suite import rewards  # pylint: disable=g-import-not-at-top
  x = np.linspace(-4, 4, 161)
  for kwargs in [dict(bounds=(0, 0.5), margin=2.0, sigmoid='gaussian', value_at_margin=0.1),
                 dict(bounds=(1.5, float('inf')), margin=1.5, sigmoid='linear', value_at_margin=0),
                 dict(bounds=(-1, 1), margin=0.0),
                 dict(bounds=(0, 0), margin=1.0, sigmoid='quadratic', value_at_margin=0.3)]:
    tolerance = rewards.make_tolerance(**kwargs)
    np.testing.assert_allclose(tolerance.batch(x), [tolerance(v) for v in x], rtol=0, atol=1e-12)
