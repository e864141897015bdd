"""locogen_suite/explore.py: `python -m locogen_suite.explore` where no window can open (as on
CI)."""

import os
import subprocess
import sys

import pytest


def _explore(*args, display=None):
  """Runs the explorer with no display, or a display that does not exist; returns the result."""
  env = {k: v for k, v in os.environ.items() if k not in ('DISPLAY', 'WAYLAND_DISPLAY')}
  if display is not None:
    env['DISPLAY'] = display
  return subprocess.run([sys.executable, '-m', 'locogen_suite.explore', *args], env=env,
                        capture_output=True, text=True, timeout=120, check=False)


def _last_line(result):
  assert 'Traceback' not in result.stderr, result.stderr
  return result.stderr.strip().splitlines()[-1]


def _only_line(result):
  """The one line the explorer printed: GLFW's own warnings must not come with it."""
  lines = (result.stdout + result.stderr).strip().splitlines()
  assert len(lines) == 1, lines
  return lines[0]


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='DISPLAY is an X11 variable.')
def test_no_display_explains_and_exits_1():
  result = _explore('--task=goto')
  assert result.returncode == 1
  message = _only_line(result)
  assert 'needs a display' in message
  # The headless route first, then a virtual display.
  assert ('record a video: python -m agents.evaluate --policy=walk_flat --task=goto '
          '--episodes=1 --video=goto.mp4') in message
  assert 'xvfb-run -a python -m locogen_suite.explore --task=goto' in message


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='DISPLAY is an X11 variable.')
def test_unreachable_display_explains_and_exits_1():
  # A display number that no X server serves: GLFW fails to initialise.
  result = _explore('--task=walk_pos_x', display=':9876')
  assert result.returncode == 1
  message = _only_line(result)
  assert 'GLFW could not open one' in message
  assert '--task=walk_pos_x --episodes=1 --video=walk_pos_x.mp4' in message
  assert 'xvfb-run -a' in message


def test_unknown_task_lists_valid_tasks():
  result = _explore('--task=bogus')
  assert result.returncode != 0
  message = _last_line(result)
  assert "Unknown task 'bogus'" in message
  assert 'walk_pos_x' in message and 'goto' in message
