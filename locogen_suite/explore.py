"""Opens dm_control's viewer on a locogen task, to look at it and poke it.

  python -m locogen_suite.explore --task=goto [--domain=locogen_ant] [--seed=0]

No policy runs: the viewer applies its default action, the middle of the actuators' range (zero).
It starts paused: space runs it, backspace restarts it and F1 lists the other keys. In goto the
goal is a mocap body, so dragging it retargets the task.

The viewer needs a window. Without a display this prints one line on how to get one and exits
with status 1 (the check is `locogen_suite.display.require_display`, shared with other viewers).
"""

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
  from locogen_suite.display import NoDisplayError, require_display  # pylint: disable=g-import-not-at-top,g-multiple-import

_DOMAIN = flags.DEFINE_string('domain', 'locogen_ant', 'The locogen domain to load.')
_TASK = flags.DEFINE_string('task', 'goto', "The domain's task to load.")
_SEED = flags.DEFINE_integer('seed', None, 'Seed for the task; every restart then replays the '
                             'same episode. By default each episode is drawn afresh.')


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
