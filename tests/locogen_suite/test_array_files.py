"""locogen_suite/array_files.py: a pool's header is checked against its data and the limits."""

import numpy as np
import pytest

from locogen_suite import array_files
from tests.test_crafted_files import npy_header
from tests.test_crafted_files import write_zip


@pytest.mark.parametrize('shape, message', [
    ((10, 15), r'qpos declares shape \(10, 15\) of float64 \(1,200 bytes\), but the file holds'),
    ((2, 10**9), r'qpos declares shape \(2, 1000000000\) of float64: 16,000,000,000 bytes, past'),
])
def test_a_pool_header_is_checked_against_the_data_and_the_limits(tmp_path, shape, message):
  path = str(tmp_path / 'pool.npz')
  write_zip(path, [('qpos.npy', npy_header(shape), 80), ('qvel.npy', npy_header((1, 14)), 112)])
  with pytest.raises(ValueError, match=message):
    array_files.load(path)


def test_a_pool_at_the_state_limit_loads_and_one_past_it_is_refused(tmp_path):
  path = str(tmp_path / 'pool.npz')
  limit = array_files.MAX_START_STATES
  write_zip(path, [('qpos.npy', npy_header((limit, 15)), limit * 15 * 8)])
  assert array_files.load(path, keys=['qpos'])['qpos'].shape == (limit, 15)
  write_zip(path, [('qpos.npy', npy_header((limit + 1, 15)), (limit + 1) * 15 * 8)])
  with pytest.raises(array_files.TooLarge, match='1,000,001 states, past the limit'):
    array_files.load(path, keys=['qpos'])


def test_arrays_at_the_byte_limit_pass_its_check_and_one_byte_more_is_refused():
  # The check runs on headers alone: nothing of this size is allocated.
  rows, width = array_files.MAX_START_STATES, array_files.MAX_POOL_BYTES // (
      array_files.MAX_START_STATES * 8)
  dtype = np.dtype(np.float64)
  assert rows * width * 8 == array_files.MAX_POOL_BYTES
  total = array_files._check('qpos', (rows, width), dtype, 1 << 40, 0)  # pylint: disable=protected-access
  assert total == array_files.MAX_POOL_BYTES
  with pytest.raises(array_files.TooLarge, match='past the limit of 512,000,000 bytes'):
    array_files._check('qvel', (1,), np.dtype(np.uint8), 1 << 40, total)  # pylint: disable=protected-access
