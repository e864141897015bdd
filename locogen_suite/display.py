"""Whether a viewer window can be opened here, with a one-line explanation when it cannot, and
`launch_viewer`, which opens dm_control's viewer already running."""

import os
import shlex
import sys
import warnings


class NoDisplayError(RuntimeError):
  """No window can be opened: there is no display, or GLFW cannot reach it."""


def _current_command():
  """Returns the command line that started this process, as a user would type it."""
  main_spec = getattr(sys.modules.get('__main__'), '__spec__', None)
  program = ['-m', main_spec.name] if main_spec else sys.argv[:1]
  return shlex.join(['python', *program, *sys.argv[1:]])


def require_display(command=None, headless=None):
  """Raises NoDisplayError, with a one-line message, unless GLFW can open a window.

  Args:
    command: The command to suggest running under xvfb-run; by default, this process's own.
    headless: A command that records the same thing to a video instead, with no display; by
      default, one that records a pretrained controller on goto.
  """
  headless = headless or ('python -m agents.evaluate --policy=walk_flat --task=goto --episodes=1 '
                          '--video=goto.mp4')
  hint = (f'Without one, record a video: {headless}; or run it under a virtual display: '
          f'xvfb-run -a {command or _current_command()}.')
  # Checked first because it is the usual case (ssh, containers, CI) and needs no GLFW.
  if sys.platform.startswith('linux') and not (os.environ.get('DISPLAY') or
                                               os.environ.get('WAYLAND_DISPLAY')):
    raise NoDisplayError(f'The viewer needs a display, and neither DISPLAY nor WAYLAND_DISPLAY '
                         f'is set. {hint}')
  try:
    import glfw  # pylint: disable=g-import-not-at-top
  except ImportError as e:
    raise NoDisplayError(f'The viewer needs GLFW, which could not be loaded ({e}). {hint}') from e
  with warnings.catch_warnings():
    # By default GLFW warns about the failure; it is reported once, below.
    warnings.simplefilter('ignore', glfw.GLFWError)
    try:
      initialised = glfw.init()
    except glfw.GLFWError:  # Where the application set glfw.ERROR_REPORTING to raise.
      initialised = False
  if not initialised:
    _, description = glfw.get_error()
    reason = description.decode(errors='replace') if description else 'no reason given'
    raise NoDisplayError(f'The viewer needs a display, but GLFW could not open one ({reason}). '
                         f'{hint}')


def launch_viewer(environment_loader, policy=None, title='Explorer'):
  """Opens dm_control's viewer on the environment, running; returns when the window closes.

  dm_control's viewer starts paused and says so only in its status panel, so a newcomer sees a
  still ant. Its pause switch is the application's private `_pause_subject`; where a dm_control
  release lacks it, this prints how to start instead.
  """
  from dm_control.viewer import application  # pylint: disable=g-import-not-at-top
  app = application.Application(title=title)
  pause = getattr(app, '_pause_subject', None)
  if getattr(pause, 'value', None) is True and hasattr(pause, 'toggle'):
    pause.toggle()  # Its `value` setter does not set the value (dm_control 1.0.x).
  if getattr(pause, 'value', None) is False:
    print('viewer running: Space pauses, Backspace restarts, F1 lists the keys.', flush=True)
  else:
    print('viewer open: press Space to run (Backspace restarts, F1 lists the keys).', flush=True)
  app.launch(environment_loader=environment_loader, policy=policy)
