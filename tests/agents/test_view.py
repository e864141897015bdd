"""agents/view.py from the command line: without a display, it says so in one line."""

import os
import subprocess
import sys

from tests import helpers

_REPO = helpers.REPO


def _python(*args, **kwargs):
  return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                        cwd=kwargs.pop('cwd', _REPO), timeout=kwargs.pop('timeout', 240), **kwargs)


def test_view_without_a_display_says_so_in_one_line(tmp_path):
  from agents import networks  # pylint: disable=g-import-not-at-top
  from agents import policies  # pylint: disable=g-import-not-at-top
  import locogen_suite  # pylint: disable=g-import-not-at-top
  spec = locogen_suite.load('locogen_ant', 'goto').observation_spec()
  keys = tuple(spec)
  config = networks.NetworkConfig(keys, networks.observation_size(spec, keys), 8, (8,))
  path = str(tmp_path / 'policy.pt')
  policies.save_policy(path, networks.GaussianPolicy(config), {'task': 'goto'})
  env = {k: v for k, v in os.environ.items()
         if k not in ('DISPLAY', 'WAYLAND_DISPLAY', 'MUJOCO_GL', 'PYOPENGL_PLATFORM')}
  result = _python(os.path.join(_REPO, 'agents', 'view.py'), f'--policy={path}', env=env)
  assert result.returncode == 1
  # One line, GLFW's warnings not included, and it names the headless route.
  [message] = (result.stdout + result.stderr).strip().splitlines()
  assert 'needs a display' in message
  assert f'python -m agents.evaluate --policy={path} --task=goto --episodes=1 --video=goto.mp4' in (
      message)
  missing = _python(os.path.join(_REPO, 'agents', 'view.py'), f'--policy={tmp_path}/none.pt',
                    env=env)
  assert missing.returncode == 1 and 'No checkpoint' in missing.stderr
  # Pretrained controllers go by name; an unknown name lists them.
  named = _python(os.path.join(_REPO, 'agents', 'view.py'), '--policy=walk_flat', env=env,
                  cwd=str(tmp_path))
  assert named.returncode == 1 and 'needs a display' in named.stderr
  unknown = _python(os.path.join(_REPO, 'agents', 'view.py'), '--policy=walk_flt', env=env)
  assert unknown.returncode == 1 and 'walk_flat, ' in unknown.stderr
