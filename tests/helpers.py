"""What test files at any depth of tests/ share: the repository's paths, and the `egl` fixture."""

import os

import pytest

# This file is tests/helpers.py: the repository is the folder that holds tests/.
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PRETRAINED = os.path.join(REPO, 'agents', 'pretrained')


# ---------------------------------------------------------------------------------------------
# Rendering through EGL.

_EGL_PACKAGES = 'libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0'


@pytest.fixture(scope='module')
def egl():
  """Skips (or fails, with LOCOGEN_REQUIRE_EGL=1) when no EGL context can be made."""
  from dm_control import _render  # pylint: disable=g-import-not-at-top
  reason = None
  if _render.BACKEND != 'egl':
    reason = (f'rendering is not through EGL (MUJOCO_GL={os.environ.get("MUJOCO_GL")!r}; '
              f'conftest.py turns it off when libEGL is missing); on Debian or Ubuntu, '
              f'apt-get install {_EGL_PACKAGES}')
  else:
    try:
      _render.Renderer(max_width=64, max_height=64).free()
    except Exception as error:  # pylint: disable=broad-except
      reason = (f'no EGL context ({error!r}); on Debian or Ubuntu, apt-get install '
                f'{_EGL_PACKAGES}')
  if reason is not None:
    if os.environ.get('LOCOGEN_REQUIRE_EGL') == '1':
      pytest.fail(reason)
    pytest.skip(reason)
