"""locogen_suite/display.py: the no-display error, and the viewer it launches (without a window
here)."""

import inspect
import sys
import warnings

import pytest

from locogen_suite import display


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='DISPLAY is an X11 variable.')
def test_require_display_raises_without_display(monkeypatch):
  monkeypatch.delenv('DISPLAY', raising=False)
  monkeypatch.delenv('WAYLAND_DISPLAY', raising=False)
  with pytest.raises(display.NoDisplayError, match='xvfb-run -a python -m agents.view'):
    display.require_display('python -m agents.view')


def test_no_display_error_is_a_runtime_error():
  assert issubclass(display.NoDisplayError, RuntimeError)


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
