r"""Writes a policy trained on the joystick task as a goto controller.

  python agents/command_to_goto.py --policy=runs/joystick_ppo_s0/policy.pt \
      --out=agents/pretrained/goto_command.pt [--slow_distance=2.0]

The network is copied unchanged; the new file records that on goto it runs through
`policies.GoalVelocity`: commanded towards the goal at full speed, slower within
--slow_distance metres, and with a zero command within goto's goal radius, where the network
itself stands still. The source file keeps driving the walk and joystick tasks as it is.
"""

import os
import sys

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags

from agents import policies
from agents.utils import checkpointing
import locogen_suite

DEFAULT_SLOW_DISTANCE = 2.0  # Metres: full speed beyond, as goto's carrot rows need.


def write(source, path, slow_distance=DEFAULT_SLOW_DISTANCE, radius=locogen_suite.GOAL_RADIUS):
  """Writes the velocity-command policy file `source` to `path` as a goto controller.

  Raises:
    CheckpointError: If `source` is not a plain policy file of a velocity-command task.
    ValueError: If `slow_distance` or `radius` is not a positive number.
  """
  for name, value in (('slow_distance', slow_distance), ('radius', radius)):
    if not policies.is_number(value) or value <= 0:
      raise ValueError(f'{name} must be a positive number of metres, got {value!r}.')
  source = policies.resolve(source)
  policy = policies.load_policy(source)  # Every field checked, as for any policy file.
  if not isinstance(policy, policies.PolicyFunction):
    raise checkpointing.CheckpointError(
        f'{source!r} already runs through {policies.wrappers(policy)}; give the plain policy '
        f'file of a joystick run.')
  task = policy.metadata.get('task')
  if 'command' not in policy.obs_keys or task != 'joystick':
    raise checkpointing.CheckpointError(
        f'{source!r} was trained on {task!r}; a goto controller by velocity needs a policy of '
        f'the joystick task, which reads a velocity command.')
  state = checkpointing.load(source)
  metadata = dict(state['metadata'], command='goal_velocity', stop_radius=float(radius),
                  slow_distance=float(slow_distance))
  policies.save(path, state['kind'], network_config=state['network_config'],
                state_dict=state['state_dict'], metadata=metadata)


def main(argv):
  del argv
  try:
    write(FLAGS.policy, FLAGS.out, FLAGS.slow_distance)
  except (checkpointing.CheckpointError, ValueError) as e:
    sys.exit(f'error: {e}')
  print(f'wrote {FLAGS.out}: {FLAGS.policy} on goto, slowing within {FLAGS.slow_distance:g} m')


if __name__ == '__main__':
  FLAGS = flags.FLAGS
  flags.DEFINE_string('policy', None, 'Policy file of a joystick run (or a pretrained name).',
                      required=True)
  flags.DEFINE_string('out', None, 'The goto controller file to write.', required=True)
  flags.DEFINE_float('slow_distance', DEFAULT_SLOW_DISTANCE,
                     'Metres from the goal within which the commanded speed falls in proportion.')
  app.run(main)
