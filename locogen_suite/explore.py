"""Opens dm_control's viewer on a locogen task, to look at it and poke it.

  python -m locogen_suite.explore --task=goto [--domain=locogen_ant] [--seed=0]

No policy runs: the viewer applies its default action, the middle of the actuators' range (zero).
It starts running (dm_control's viewer would start paused): space pauses it, backspace restarts
it and F1 lists the other keys. In goto the goal is a mocap body, so dragging it retargets the
task.

The viewer needs a window. Without a display this prints one line, with a command that records a
video of a pretrained controller on the task instead, and exits with status 1 (the check is
`locogen_suite.display.require_display`, shared with other viewers).
"""

import sys

from absl import app
from absl import flags

import locogen_suite  # It keeps GLFW quiet where there is no display: require_display() says so.
from locogen_suite import display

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
    display.require_display(headless=f'python -m agents.evaluate --policy=walk_flat '
                            f'--task={_TASK.value} --episodes=1 --video={_TASK.value}.mp4')
  except (ValueError, display.NoDisplayError) as e:
    sys.exit(str(e))
  display.launch_viewer(load, title=f'{_DOMAIN.value} {_TASK.value}')


if __name__ == '__main__':
  app.run(main)
