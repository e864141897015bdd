"""Tests of `python -m locogen_suite.explore` where no window can open (as on CI)."""

import inspect
import os
import subprocess
import sys
import warnings

import pytest

from locogen_suite import display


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


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='DISPLAY is an X11 variable.')
def test_require_display_raises_without_display(monkeypatch):
  monkeypatch.delenv('DISPLAY', raising=False)
  monkeypatch.delenv('WAYLAND_DISPLAY', raising=False)
  with pytest.raises(display.NoDisplayError, match='xvfb-run -a python -m agents.view'):
    display.require_display('python -m agents.view')


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='DISPLAY is an X11 variable.')
def test_importing_locogen_suite_without_a_display_prints_nothing():
  # Without MUJOCO_GL, dm_control tries GLFW at import, which warns in two lines without X.
  env = {k: v for k, v in os.environ.items()
         if k not in ('DISPLAY', 'WAYLAND_DISPLAY', 'MUJOCO_GL', 'PYOPENGL_PLATFORM')}
  result = subprocess.run([sys.executable, '-c', 'import locogen_suite, agents'], env=env,
                          capture_output=True, text=True, timeout=120, check=False)
  assert result.returncode == 0 and result.stderr == '' and result.stdout == ''


def _application():
  """dm_control.viewer.application, imported without GLFW's no-display warning."""
  with warnings.catch_warnings():
    warnings.filterwarnings('ignore', message=r'\(65550\)', module='glfw')
    from dm_control.viewer import application  # pylint: disable=g-import-not-at-top
  return application


class _FakeApplication:
  """dm_control's viewer Application as far as launch_viewer uses it, without a window."""

  def __init__(self, title):
    from dm_control.viewer import util  # pylint: disable=g-import-not-at-top
    self.title = title
    self._pause_subject = util.ObservableFlag(True)  # As dm_control's starts.
    self.launched = None

  def launch(self, environment_loader, policy=None):
    self.launched = (environment_loader, policy, self._pause_subject.value)


def test_the_viewer_starts_running_and_says_how_to_pause(monkeypatch, capsys):
  application = _application()
  apps = []
  monkeypatch.setattr(application, 'Application',
                      lambda title: apps.append(_FakeApplication(title)) or apps[-1])
  loader, policy = object(), object()
  display.launch_viewer(loader, policy=policy, title='goto')
  [app] = apps
  assert app.title == 'goto' and app.launched == (loader, policy, False)  # Not paused.
  assert 'Space pauses' in capsys.readouterr().out


def test_without_the_private_pause_switch_the_viewer_says_press_space(monkeypatch, capsys):
  application = _application()

  class Older(_FakeApplication):
    def __init__(self, title):
      super().__init__(title)
      del self._pause_subject

    def launch(self, environment_loader, policy=None):
      pass

  monkeypatch.setattr(application, 'Application', Older)
  display.launch_viewer(object(), title='goto')
  assert 'press Space to run' in capsys.readouterr().out


def test_dm_controls_viewer_still_starts_paused_behind_the_switch_we_flip():
  # launch_viewer relies on Application._pause_subject, a private ObservableFlag(True), whose
  # toggle() unpauses. Read from the installed source, as building one needs a window.
  from dm_control.viewer import util  # pylint: disable=g-import-not-at-top
  source = inspect.getsource(_application().Application.__init__)
  assert 'self._pause_subject = util.ObservableFlag(True)' in source
  flag = util.ObservableFlag(True)
  flag.toggle()
  assert flag.value is False
