"""What test files at any depth of tests/ share: the repository's paths, and the `egl` fixture."""

import importlib.util
import os
import re

from absl import flags
import pytest

# This file is tests/helpers.py: the repository is the folder that holds tests/.
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PRETRAINED = os.path.join(REPO, 'agents', 'pretrained')


def load_script(path):
  """A command-line script of the repository (`benchmarks/NAME.py`) as a module, to test its
  functions. Scripts define absl flags of the same names (`--out`) in the one global FLAGS, so a
  name that is already defined is lent to the script while it loads and then given back: the
  tests call functions, not flags, and the flags of the modules loaded before stay theirs."""
  path = os.path.join(REPO, path)
  with open(path) as f:
    names = set(re.findall(r"DEFINE_\w+\(\s*'(\w+)'", f.read()))
  taken = {name: flags.FLAGS[name] for name in names & set(flags.FLAGS)}
  for name in taken:
    delattr(flags.FLAGS, name)
  spec = importlib.util.spec_from_file_location(os.path.basename(path)[:-len('.py')], path)
  module = importlib.util.module_from_spec(spec)
  try:
    spec.loader.exec_module(module)
  finally:
    for name, flag in taken.items():
      if name in flags.FLAGS:
        delattr(flags.FLAGS, name)
      flags.FLAGS[name] = flag
  return module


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
