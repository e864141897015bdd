"""Whether a viewer window can be opened here, with a one-line explanation when it cannot."""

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


def require_display(command=None):
  """Raises NoDisplayError, with a one-line message, unless GLFW can open a window.

  Args:
    command: The command to suggest running under xvfb-run; by default, this process's own.
  """
  hint = (f'Run it under a virtual display (xvfb-run -a {command or _current_command()}), or '
          'render frames offscreen with MUJOCO_GL=egl instead.')
  # Checked first because it is the usual case (ssh, containers, CI) and needs no GLFW.
  if sys.platform.startswith('linux') and not (os.environ.get('DISPLAY') or
                                               os.environ.get('WAYLAND_DISPLAY')):
    raise NoDisplayError('The viewer needs a display, but neither DISPLAY nor WAYLAND_DISPLAY '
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
