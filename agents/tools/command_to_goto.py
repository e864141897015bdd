r"""Writes a policy trained on the joystick task as a goto controller.

  python -m agents.tools.command_to_goto --policy=runs/joystick_ppo_s0/policy.pt \
      --out=agents/pretrained/goto_command.pt [--slow_distance=2.0]

The network is copied unchanged; the new file records that on goto it runs through
`policies.GoalVelocity`: commanded towards the goal at full speed, slower within
--slow_distance metres, and with a zero command within goto's goal radius, where the network
itself stands still (`policies.save_goal_velocity`, which the command method's runs call too).
The source file keeps driving the walk and joystick tasks as it is.
"""

import os
import sys

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags

from agents import policies
from agents.utils import checkpointing


def main(argv):
  del argv
  try:
    policies.save_goal_velocity(FLAGS.policy, FLAGS.out, FLAGS.slow_distance)
  except (checkpointing.CheckpointError, ValueError) as e:
    sys.exit(f'error: {e}')
  print(f'wrote {FLAGS.out}: {FLAGS.policy} on goto, slowing within {FLAGS.slow_distance:g} m')


if __name__ == '__main__':
  FLAGS = flags.FLAGS
  flags.DEFINE_string('policy', None, 'Policy file of a joystick run (or a pretrained name).',
                      required=True)
  flags.DEFINE_string('out', None, 'The goto controller file to write.', required=True)
  flags.DEFINE_float('slow_distance', policies.SLOW_DISTANCE,
                     'Metres from the goal within which the commanded speed falls in proportion.')
  app.run(main)
