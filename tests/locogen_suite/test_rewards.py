"""locogen_suite/rewards.py: a tolerance equals dm_control's, and gives one value (a float) and
an array of them (an array) alike."""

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


@pytest.mark.parametrize('kwargs', [
    dict(bounds=(0, 0.5), margin=2.0, sigmoid='gaussian', value_at_margin=0.1),
    dict(bounds=(1.5, float('inf')), margin=1.5, sigmoid='linear', value_at_margin=0),
    dict(bounds=(-1, 1), margin=0.0),
    dict(bounds=(0, 0), margin=1.0, sigmoid='quadratic', value_at_margin=0.3)])
def test_a_tolerance_gives_an_array_what_it_gives_each_float(kwargs):
  tolerance = rewards.make_tolerance(**kwargs)
  x = np.concatenate([np.linspace(-4, 4, 161), [1e200, -1e200, np.inf]])
  with np.errstate(over='ignore', invalid='ignore'):  # Far out, (d * scale) ** 2 is inf: exp 0.
    values = [tolerance(float(v)) for v in x]
    array, grid = tolerance(x), tolerance(x.reshape(4, -1))
  assert all(isinstance(v, float) for v in values)
  # Bit for bit but for numpy's exp, which may differ from math's in the last place.
  np.testing.assert_allclose(array, values, rtol=1e-15, atol=0)
  np.testing.assert_allclose(grid, np.reshape(values, (4, -1)), rtol=1e-15, atol=0)
  if kwargs['margin'] == 0 or kwargs['sigmoid'] == 'linear':  # No exp: the same bits.
    np.testing.assert_array_equal(array, values)


# Known answers: (x, value) of linear from 1 at 1.5 to 0 at 0 (bounds (1.5, inf), margin 1.5) and
# of gaussian 0.1 at 1 m/s (bounds (0, 0), margin 1): 0.1 ** (d ** 2) at a distance d.
_LINEAR = ((1.5, 1.0), (3.0, 1.0), (np.inf, 1.0), (0.75, 0.5), (0.0, 0.0), (-2.0, 0.0),
           (1.2, 0.8), (np.nan, 0.0))
_GAUSSIAN = ((0.0, 1.0), (1.0, 0.1), (-1.0, 0.1), (0.5, 0.1 ** 0.25), (2.0, 1e-4), (-3.0, 1e-9),
             (40.0, 0.0))


@pytest.mark.parametrize('kwargs, answers', [
    (dict(bounds=(1.5, np.inf), margin=1.5, sigmoid='linear', value_at_margin=0), _LINEAR),
    (dict(margin=1.0, sigmoid='gaussian', value_at_margin=0.1), _GAUSSIAN)])
def test_tolerances_give_known_answers_on_floats_and_arrays(kwargs, answers):
  tolerance = rewards.make_tolerance(**kwargs)
  x, expected = (np.array(column) for column in zip(*answers))
  for v, e in answers:
    assert tolerance(float(v)) == pytest.approx(e, rel=1e-12, abs=1e-300), v
  with np.errstate(invalid='ignore'):  # inf - inf, at x = inf inside the bounds.
    values = tolerance(x)
  np.testing.assert_allclose(values, expected, rtol=1e-12, atol=1e-300)
  assert values.shape == x.shape


def test_linear_and_gaussian_take_bounds_and_margins_per_state():
  # A joystick's tolerances: each state's command speed s sets bounds (s, s) and margin s.
  speed = np.array([1.0, 2.0, 3.0, 0.5])
  along = np.array([1.0, 1.0, 4.5, 2.0])
  np.testing.assert_allclose(rewards.linear(along, (speed, speed), speed), [1.0, 0.5, 0.5, 0.0])
  for s, a in zip(speed, along):
    assert rewards.linear(float(a), (float(s), float(s)), float(s)) == (
        rewards.make_tolerance((s, s), s, 'linear', 0.0)(float(a)))
  margin = np.array([0.3, 1.0, 1.0])
  np.testing.assert_allclose(rewards.gaussian(np.array([0.3, 0.0, -2.0]), (0.0, 0.0), margin),
                             [0.1, 1.0, 1e-4], rtol=1e-12)
  assert rewards.gaussian(0.3, (0.0, 0.0), 0.3) == pytest.approx(0.1, rel=1e-12)


def test_functions_are_maths_for_a_float_and_numpys_for_an_array():
  assert rewards.functions(1.5).exp is math.exp
  assert rewards.functions(np.float64(1.5)).hypot is math.hypot  # numpy's float64 is a float.
  assert rewards.functions(np.ones(3)) is np
  assert rewards.functions(1.5).where(False, 1.0, 2.0) == 2.0
