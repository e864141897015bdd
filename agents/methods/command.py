"""`command`: one network that follows every velocity command, warm-started from a walker.

A walker along any heading (`walk_takeover`) already follows the joystick's full-speed commands:
a unit heading is a full-speed velocity command, and it sees both through the same `command`
observation. What it has never met is the rest of the joystick task: stands, lower speeds,
reversals at speed, and kicks. So the run starts from its network and, with PPO on the joystick
task, widens the commands along a curriculum (`locogen_ant.CURRICULA['warm_start']`): full-speed
commands whose heading changes, then the task's own distribution, then pushes.

Two things keep the walker while the critic is new: the first `value_warmup_updates` updates fit
the value network alone, on the starting policy's own rollouts, so that the policy's first
advantages are not a fresh critic's noise; and the fast recipe's small steps (256 environments of
16 steps, the std floor) keep each update close to the policy it starts from.

The run writes `policy.pt` (the joystick policy, which walks the walk tasks unchanged) and, beside
it, `goto.pt`: the same network on goto through `policies.GoalVelocity`, commanded towards the
goal and with a zero command inside its radius (`policies.save_goal_velocity`).
"""

import os

from agents import policies
from agents.experiments import overrides
from agents.experiments.builder import Builder
from agents.learners import ppo as ppo_learner
from agents.methods import ppo
from agents.methods import takeover
from locogen_suite import locogen_ant

NAME = 'command'
HELP = ('the joystick task warm-started from walk_takeover, on a command curriculum '
        '(stands, speeds, reversals, then pushes)')
TASKS = ('joystick',)
# The fast recipe's shape; 30M steps is about 25 minutes at 20k steps/s. The value warm-up is
# 100 updates of 4,096 steps (0.4M steps).
PRESET = dict(hidden=(64, 64), activation='tanh', num_envs=256, num_steps=30_000_000,
              init_policy='walk_takeover',
              learner=dict(rollout_length=16, min_action_std=0.2, value_warmup_updates=100))
CURRICULUM = 'warm_start'
KEYS = takeover.KEYS  # The walker's observations: the torso's tilt, not its world yaw.
OVERLAPS = True
FINE_TUNES = True
# command_rough: walk_command fine-tuned on rough ground (locogen_suite/terrain.py), 5M steps.
CONTROLLERS = {'command': 'goto_command.pt', 'command_rough': 'goto_command_rough.pt'}
GOTO_FILE = 'goto.pt'


def goto_file(policy_path):
  """Where a run that writes `policy_path` writes its goto controller: beside it."""
  return os.path.join(os.path.dirname(policy_path), GOTO_FILE)


def builder(config):
  settings = overrides.settings(config, ppo_learner.PPOConfig())
  task_kwargs = dict(config.task_kwargs)
  task_kwargs.setdefault('curriculum', CURRICULUM)

  def save_policy(path, policy, metadata):
    policies.save_policy(path, policy, metadata)
    policies.save_goal_velocity(path, goto_file(path))

  def stage_at(steps):
    return locogen_ant.curriculum_stage(task_kwargs['curriculum'], steps)

  return Builder(settings, ppo.learner_factory(config, settings), save_policy=save_policy,
                 keys=KEYS, task_kwargs=task_kwargs, stage_at=stage_at)
