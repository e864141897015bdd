"""Opens dm_control's viewer on a locogen task, to look at it and poke it.

  python -m locogen_suite.explore --task=goto [--domain=locogen_ant] [--seed=0]

No policy runs: the viewer applies its default action, the middle of the actuators' range (zero).
It starts paused: space runs it, backspace restarts it and F1 lists the other keys. In goto the
goal is a mocap body, so dragging it retargets the task.

The viewer needs a window. Without a display this prints one line on how to get one and exits
with status 1; `require_display` holds that check for other viewers to share.
"""

import os
import shlex
import sys
import warnings

from absl import app
from absl import flags

with warnings.catch_warnings():
  # Importing dm_control tries GLFW, as an OpenGL backend and for the viewer's windows, and GLFW
  # warns when there is no display; require_display() reports that case in one line instead.
  # (Under `python -m` the package, and dm_control's backend probe, are imported before this.)
  warnings.filterwarnings('ignore', module='glfw')
  from dm_control import viewer  # pylint: disable=g-import-not-at-top
  import locogen_suite  # pylint: disable=g-import-not-at-top

_DOMAIN = flags.DEFINE_string('domain', 'locogen_ant', 'The locogen domain to load.')
_TASK = flags.DEFINE_string('task', 'goto', "The domain's task to load.")
_SEED = flags.DEFINE_integer('seed', None, 'Seed for the task; every restart then replays the '
                             'same episode. By default each episode is drawn afresh.')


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


def main(argv):
  if len(argv) > 1:
    raise app.UsageError(f'Unexpected arguments: {argv[1:]}')
  task_kwargs = {} if _SEED.value is None else {'random': _SEED.value}

  def load():
    return locogen_suite.load(_DOMAIN.value, _TASK.value, task_kwargs=task_kwargs)

  try:
    # Loaded once here so that a wrong name is reported as itself, display or not. The viewer
    # calls `load` for its own environment, and again at each restart.
    load()
    require_display()
  except (ValueError, NoDisplayError) as e:
    sys.exit(str(e))
  viewer.launch(environment_loader=load, title=f'{_DOMAIN.value} {_TASK.value}')


if __name__ == '__main__':
  app.run(main)
