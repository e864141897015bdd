"""locogen_suite/array_files.py: a pool's header is checked against its data and the limits."""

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
