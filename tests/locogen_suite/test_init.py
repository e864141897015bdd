"""locogen_suite/__init__.py: `load`, the registration with dm_control.suite, a quiet import."""

import importlib
import os
import subprocess
import sys
import types

from dm_control import suite
import numpy as np
import pytest

import locogen_suite
from locogen_suite import locogen_ant

_DOMAIN = 'locogen_ant'
_TASKS = ('walk', 'walk_pos_x', 'walk_neg_x', 'walk_pos_y', 'walk_neg_y', 'goto')
_ALL_TASKS = _TASKS + ('joystick', 'walk_rough', 'goto_rough', 'goto_obstacles')
_NUM_ACTIONS = 8


def test_unknown_domain_lists_the_valid_domains():
  with pytest.raises(ValueError, match='locogen_ant'):
    locogen_suite.load('cheetah_ant', 'goto')


def test_unknown_task_lists_the_valid_tasks():
  with pytest.raises(ValueError) as error:
    locogen_suite.load(_DOMAIN, 'run')
  for task_name in _TASKS:
    assert repr(task_name) in str(error.value)


# ---------------------------------------------------------------------------------------------
# Registration with dm_control.suite.

def test_dm_control_suite_loads_every_task():
  for task_name in _ALL_TASKS:
    env = suite.load(_DOMAIN, task_name, task_kwargs={'random': 0})
    assert isinstance(env.physics, locogen_ant.Physics)
    env.reset()
    assert env.step(np.zeros(_NUM_ACTIONS)).reward is not None
  assert set(suite.TASKS_BY_DOMAIN[_DOMAIN]) == set(_ALL_TASKS)


def test_reimporting_and_reloading_is_harmless():
  all_tasks = suite.ALL_TASKS
  by_domain = dict(suite.TASKS_BY_DOMAIN)
  import locogen_suite as again  # pylint: disable=g-import-not-at-top,reimported
  assert again is locogen_suite
  importlib.reload(locogen_suite)
  locogen_suite._register_with_dm_control()  # pylint: disable=protected-access
  assert suite.ALL_TASKS == all_tasks
  assert len(set(suite.ALL_TASKS)) == len(suite.ALL_TASKS)
  assert suite.TASKS_BY_DOMAIN == by_domain
  assert suite._DOMAINS[_DOMAIN] is locogen_ant  # pylint: disable=protected-access
  suite.load(_DOMAIN, 'goto').reset()


def test_registration_refuses_to_replace_another_domain(monkeypatch):
  impostor = types.ModuleType('someone_else.locogen_ant')
  monkeypatch.setitem(suite._DOMAINS, _DOMAIN, impostor)  # pylint: disable=protected-access
  with pytest.raises(ImportError, match='someone_else.locogen_ant'):
    locogen_suite._register_with_dm_control()  # pylint: disable=protected-access
  assert suite._DOMAINS[_DOMAIN] is impostor  # pylint: disable=protected-access
  monkeypatch.undo()
  assert suite._DOMAINS[_DOMAIN] is locogen_ant  # pylint: disable=protected-access
  suite.load(_DOMAIN, 'goto').reset()


# ---------------------------------------------------------------------------------------------
# Importing without a display.

@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='DISPLAY is an X11 variable.')
def test_importing_locogen_suite_without_a_display_prints_nothing():
  # Without MUJOCO_GL, dm_control tries GLFW at import, which warns in two lines without X.
  env = {k: v for k, v in os.environ.items()
         if k not in ('DISPLAY', 'WAYLAND_DISPLAY', 'MUJOCO_GL', 'PYOPENGL_PLATFORM')}
  result = subprocess.run([sys.executable, '-c', 'import locogen_suite, agents'], env=env,
                          capture_output=True, text=True, timeout=120, check=False)
  assert result.returncode == 0 and result.stderr == '' and result.stdout == ''
