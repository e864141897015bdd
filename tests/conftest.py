"""Test-wide settings: render headless through EGL (Mesa on CPU) unless the caller chose a backend."""

import ctypes.util
import os

if 'MUJOCO_GL' not in os.environ:
  # With MUJOCO_GL=egl and no libEGL, dm_control cannot even be imported, so every test would
  # fail. Without it, rendering is switched off and the rendering tests skip, naming the packages.
  os.environ['MUJOCO_GL'] = 'egl' if ctypes.util.find_library('EGL') else 'disable'
if os.environ['MUJOCO_GL'] in ('egl', 'osmesa'):
  os.environ.setdefault('PYOPENGL_PLATFORM', os.environ['MUJOCO_GL'])


def pytest_configure(config):
  config.addinivalue_line('markers',
                          'slow: takes tens of seconds (builds and installs the package); still '
                          'part of the default run.')
