r"""Opens dm_control's viewer with a trained policy driving.

  python agents/view.py --policy=agents/pretrained/walk_pos_x.pt [--task=goto] [--seed=0]

In goto the goal is a mocap body: double-click it, then Ctrl+right-drag to move it, and the task
(and so the policy's command) follows it. Without a display this prints one line on how to get
one and exits with status 1.
"""

import os
import sys

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags

import locogen_suite
from locogen_suite import display
from agents import checkpointing
from agents import policies

flags.DEFINE_string('policy', None, 'Policy file to run.', required=True)
flags.DEFINE_string('task', None, 'Task; defaults to the one the policy was trained on.')
flags.DEFINE_integer('seed', None, 'Seed for the task.')
FLAGS = flags.FLAGS


def main(argv):
  del argv
  try:
    policy = policies.load_policy(FLAGS.policy)
    task = FLAGS.task or policy.metadata.get('task', 'goto')
    kwargs = {} if FLAGS.seed is None else {'random': FLAGS.seed}
    locogen_suite.load('locogen_ant', task, task_kwargs=kwargs)  # Reports a bad name first.
    display.require_display()
  except (ValueError, checkpointing.CheckpointError, display.NoDisplayError) as e:
    sys.exit(str(e))
  from dm_control import viewer  # pylint: disable=g-import-not-at-top
  viewer.launch(lambda: locogen_suite.load('locogen_ant', task, task_kwargs=kwargs),
                policy=policy, title=f'{task}: {FLAGS.policy}')


if __name__ == '__main__':
  app.run(main)
