"""Crafted start-state pools (issue 24), refused where the walk tasks read them."""

import pytest

from locogen_suite import array_files
from locogen_suite import locogen_ant
from tests import test_crafted_files as crafted


def test_the_issues_pool_is_refused_quickly_with_little_memory(tmp_path):
  path = str(tmp_path / 'zeros.npz')
  crafted.write_zero_pool(path, 10_000_000)
  result = crafted.probe('start_states', path)
  assert result['error'].startswith(
      f"TooLarge: start_states file {path!r}: qpos declares shape (10000000, 15) of float64: "
      f'10,000,000 states, past the limit of {array_files.MAX_START_STATES:,} states'), result
  assert result['seconds'] < 2 and result['peak_mb'] < 1024, result
  with pytest.raises(ValueError, match='MAX_START_STATES'):
    locogen_ant.Walk(start_states=path)


def test_a_header_that_declares_more_than_the_file_holds_is_refused(tmp_path):
  path = str(tmp_path / 'pool.npz')
  crafted.write_zip(path, [('qpos.npy', crafted.npy_header((10, 15)), 80),
                            ('qvel.npy', crafted.npy_header((10, 14)), 1120)])
  with pytest.raises(ValueError, match=r"start_states file '.*pool.npz' cannot be read .*qpos "
                                       r'declares shape \(10, 15\) of float64 \(1,200 bytes\)'):
    locogen_ant.load_start_states(path)
