"""`takeover`: the four walking primitives as one network, trained where they take over.

The Ant is the same Ant turned by any yaw, and the floor is the same floor: walking along +y is
walking along +x in a world turned a quarter. So one network that sees the torso's tilt
(`observations.torso_gravity`) and the heading in its yaw frame, instead of the whole world
orientation, walks along every heading alike, and each primitive is that network commanded along
its own world axis (`policies.FixedHeading`).

It is trained with PPO on `walk` whose heading turns mid-episode, by a quarter turn either way or
a half turn, every `CHANGE_INTERVAL` seconds on average (`Walk`'s `change_interval`). After a
turn the network is mid-stride along another axis, in exactly the state in which one primitive
takes over from another; every one of its steps, before and after a turn, is a primitive's
own, so every step is learned. Episodes still start from rest, as the primitives' do.

The run writes, beside `policy.pt` (the walker along any heading, run on goto through
`policies.StopAtGoal`), the four primitive files `walk_pos_x.pt` ... `walk_neg_y.pt`, which
steer, the selector, block_alternate and the switch protocol read by name.
"""

import os

from agents import policies
from agents.envs import environments
from agents.experiments import overrides
from agents.experiments.builder import Builder
from agents.learners import ppo as ppo_learner
from agents.methods import ppo
import locogen_suite

NAME = 'takeover'
HELP = 'the four primitives as one network, trained on walk with heading turns (takeovers)'
TASKS = ('walk', 'walk_rough')  # walk_rough: fine-tuning on rough ground (--init_policy).
# The ten-minute recipe's shape (benchmarks/time_to_walk.py), run for about 50 minutes.
PRESET = dict(hidden=(64, 64), activation='tanh', num_envs=256, num_steps=16_000_000,
              learner=dict(rollout_length=16, min_action_std=0.2))
CHANGE_INTERVAL = 3.0  # Mean seconds between turns: the switch protocol hands over at 3 s.
KEYS = ('joint_angles', 'joint_velocities', 'torso_height', 'torso_gravity', 'torso_velocity',
        'torso_angular_velocity', 'command')
# --overlap: the learner updates on one rollout while the actor collects the next.
OVERLAPS = True
FINE_TUNES = True
CONTROLLERS = {'takeover_walk': 'walk_takeover.pt'}


def primitive_file(policy_path, task):
  """Where a run that writes `policy_path` writes the primitive of `task` (a walk task of
  locogen_suite.HEADINGS): beside it."""
  return os.path.join(os.path.dirname(policy_path), f'{task}.pt')


def builder(config):
  radius = environments.task_facts(config.domain, 'goto').goal_radius
  settings = overrides.settings(config, ppo_learner.PPOConfig())

  def save_policy(path, policy, metadata):
    policies.save_policy(path, policy, metadata, stop_at_goal=radius)
    for task, heading in locogen_suite.HEADINGS.items():
      policies.save_fixed_heading(primitive_file(path, task), policy, heading,
                                  dict(metadata, task=task))

  # The walk task with turns: the run's own environments, stepped in one MuJoCo batch.
  task_kwargs = dict(config.task_kwargs)
  task_kwargs.setdefault('change_interval', CHANGE_INTERVAL)
  # On ground it can see (height_scan=True), the network reads the scan too, after the rest:
  # a walker warm-started onto it is widened (training.initialize_policy).
  keys = KEYS + (('height_scan',) if task_kwargs.get('height_scan') else ())
  return Builder(settings, ppo.learner_factory(config, settings), save_policy=save_policy,
                 keys=keys, task_kwargs=task_kwargs)
