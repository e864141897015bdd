"""agents/tools/command_to_goto.py and `policies.save_goal_velocity`: a joystick policy made a
goal-velocity controller for goto."""

import subprocess
import sys

import pytest

from agents import networks
from agents import policies
from agents.utils import checkpointing
import locogen_suite
from tests import helpers


def _env(seed=0, **kwargs):
  return locogen_suite.load('locogen_ant', 'joystick', task_kwargs=dict(kwargs, random=seed))


def _joystick_policy_file(path, task='joystick'):
  env = _env()
  from agents.envs import environments  # pylint: disable=g-import-not-at-top
  keys = environments.observation_keys(environments.task_facts('locogen_ant', 'joystick'),
                                       env.observation_spec())
  config = networks.NetworkConfig(obs_keys=keys,
                                  obs_dim=networks.observation_size(env.observation_spec(), keys),
                                  action_dim=8, hidden=(8,), activation='tanh')
  policies.save_policy(path, networks.GaussianPolicy(config), metadata={'task': task})


def test_command_to_goto_writes_a_goal_velocity_controller(tmp_path):
  source, out = tmp_path / 'joystick.pt', tmp_path / 'goto.pt'
  _joystick_policy_file(source)
  policies.save_goal_velocity(source, out, slow_distance=1.5)
  policy = policies.load_policy(out)
  assert isinstance(policy, policies.GoalVelocity)
  assert (policy.radius, policy.slow_distance) == (locogen_suite.GOAL_RADIUS, 1.5)
  assert isinstance(policies.load_policy(source), policies.PolicyFunction)  # Unchanged.
  goto = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  time_step = goto.reset()
  assert goto.action_spec().shape == policy(time_step).shape


def test_command_to_goto_refuses_what_is_not_a_joystick_policy(tmp_path):
  walk = tmp_path / 'walk.pt'
  _joystick_policy_file(walk, task='walk')
  with pytest.raises(checkpointing.CheckpointError, match='needs a policy of the joystick task'):
    policies.save_goal_velocity(walk, tmp_path / 'out.pt')
  with pytest.raises(checkpointing.CheckpointError, match='already runs through'):
    policies.save_goal_velocity('walk_flat', tmp_path / 'out.pt')
  with pytest.raises(ValueError, match='slow_distance must be a positive number'):
    policies.save_goal_velocity(walk, tmp_path / 'out.pt', slow_distance=0)


def test_the_command_line_writes_the_controller(tmp_path):
  source, out = tmp_path / 'joystick.pt', tmp_path / 'goto.pt'
  _joystick_policy_file(source)
  done = subprocess.run([sys.executable, '-m', 'agents.tools.command_to_goto',
                         f'--policy={source}', f'--out={out}'], cwd=helpers.REPO,
                        capture_output=True, text=True, timeout=120, check=False)
  assert done.returncode == 0, done.stderr
  assert isinstance(policies.load_policy(out), policies.GoalVelocity)
