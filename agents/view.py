r"""Opens dm_control's viewer with a trained policy, or the planner, driving.

  python agents/view.py --policy=walk_flat [--task=goto] [--seed=0]
  python agents/view.py --policy=runs/walk_neg_y_ppo_s0/policy.pt
  python agents/view.py --policy=mpc [--task=goto] [--mpc=horizon=0.5,num_samples=128]

`--policy` is a policy file or the name of a pretrained controller (the files in
agents/pretrained), which works from any folder, as does `python -m agents.view`. `--policy=mpc`
is the sampling-based planner (agents/planning/planner.py); it prints its real-time factor every
10 s. The viewer starts running (dm_control's own starts paused); Space pauses it. In the
viewer, goto has no time limit, and the goal is a mocap body that the task (and so the
controller's command) follows:
  - double-click the goal (left button) to select it;
  - Ctrl+Shift+right-drag moves it over the floor: drag left/right to move it across the view,
    up/down to move it away from / towards the camera;
  - Ctrl+right-drag moves it in the vertical plane facing the camera; as the goal is kept on the
    floor, only the left/right part of the drag counts (up/down does nothing);
  - Ctrl+left-drag would rotate it; the goal is kept level.
The goal is put back on the floor before every step, so while paused (Space) a drag may lift it
until the simulation runs again. Backspace starts a new episode (after a fall, for instance).
Without a display this prints one line, with the evaluate.py command that records the same as a
video instead, and exits with status 1.
"""

import os
import shlex
import sys

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags

from agents import policies
from agents.utils import checkpointing
import locogen_suite
from locogen_suite import display

flags.DEFINE_string('policy', None, 'Policy file to run, the name of a pretrained controller in '
                    'agents/pretrained (walk_flat, walk_pos_x, goto_steer, ...), or mpc for the '
                    'sampling-based planner.', required=True)
flags.DEFINE_string('task', None, 'Task; defaults to the one the policy was trained on (goto for '
                    'mpc).')
flags.DEFINE_integer('seed', None, 'Seed for the task.')
flags.DEFINE_string('mpc', None, 'With --policy=mpc: planner options as NAME=VALUE,... such as '
                    'horizon=0.5,num_samples=128 or preset=responsive.')
FLAGS = flags.FLAGS


def main(argv):
  del argv
  import agents  # pylint: disable=g-import-not-at-top
  from agents.envs import viewer_goal  # pylint: disable=g-import-not-at-top
  from agents.planning import planner  # pylint: disable=g-import-not-at-top
  try:
    if FLAGS.policy == 'mpc':
      policy, options = None, planner.parse_options(FLAGS.mpc)
      planner.make_config(**options)  # Reports a bad option before the window opens.
      task = FLAGS.task or 'goto'
    else:
      policy = policies.load_policy(policies.resolve(FLAGS.policy))
      task = FLAGS.task or policy.metadata.get('task', 'goto')
    kwargs = {} if FLAGS.seed is None else {'random': FLAGS.seed}
    if task == 'goto':
      kwargs['time_limit'] = float('inf')  # Walk to goal after goal, until the window closes.
    env = locogen_suite.load('locogen_ant', task, task_kwargs=kwargs)  # Reports a bad name first.
    display.require_display(headless=f'python -m agents.evaluate '
                            f'--policy={shlex.quote(FLAGS.policy)} --task={task} --episodes=1 '
                            f'--video={task}.mp4')
  except (ValueError, checkpointing.CheckpointError, display.NoDisplayError) as e:
    sys.exit(str(e))
  if policy is None:  # The planner plans from this env's physics, so it is built for it.
    policy = agents.mpc_policy(env, verbose=True, report_every=10.0, **options)
  try:
    display.launch_viewer(lambda: env, policy=viewer_goal.keep_goal_on_floor(env, policy),
                          title=f'{task}: {FLAGS.policy}')
  finally:
    if hasattr(policy, 'close'):
      policy.close()


if __name__ == '__main__':
  app.run(main)
