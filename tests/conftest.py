"""Test-wide settings: render headless through EGL (Mesa on CPU) unless the caller chose a backend."""

import os

os.environ.setdefault('MUJOCO_GL', 'egl')
os.environ.setdefault('PYOPENGL_PLATFORM', os.environ['MUJOCO_GL'])
