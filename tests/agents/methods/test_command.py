"""agents/methods/command.py: the joystick run warm-started from walk_takeover, its curriculum
moved on by the training loop, and the goto controller it writes.

The curriculum's stages are tested in tests/locogen_suite/test_locogen_ant_joystick.py, the value
warm-up in tests/agents/learners/test_ppo.py, and pushes in the batch in
tests/agents/envs/test_rollout_env.py.
"""

import csv

import pytest
import torch

from agents import experiments
from agents import policies
from agents.experiments import training
from agents.methods import command


class _Environment:
  """Records the functions `call` runs on it."""

  def __init__(self):
    self.calls = []

  def call(self, function):
    self.calls.append(function)


def _stage_of(function):
  class Task:
    stage = None

    def set_stage(self, stage):
      self.stage = stage

  env = type('Env', (), {'task': Task()})()
  function(env)
  return env.task.stage


def test_the_loop_moves_the_environments_on_only_when_a_stage_starts():
  environment = _Environment()
  curriculum = training._Curriculum(environment, lambda steps: int(steps >= 100))  # pylint: disable=protected-access
  assert [curriculum.update(s) for s in (0, 50, 99, 100, 400)] == [0, 0, 0, 1, 1]
  assert [_stage_of(f) for f in environment.calls] == [0, 1]
  # A resumed run past a stage's start is put on that stage at its first update.
  resumed = _Environment()
  training._Curriculum(resumed, lambda steps: int(steps >= 100)).update(300)  # pylint: disable=protected-access
  assert [_stage_of(f) for f in resumed.calls] == [1]


def _rows(path):
  with open(path) as f:
    return list(csv.DictReader(f))


def test_a_run_starts_from_walk_takeover_logs_its_stages_and_writes_a_goto_controller(tmp_path):
  # 8 environments x 16 steps: about 128 steps an update; kicks come from step 384 on.
  curriculum = ((0, {}), (384, {'push_speed': 1.0, 'push_interval': 0.1}))
  config = experiments.TrainConfig(
      task='joystick', agent='command', num_steps=6 * 128, num_envs=8, num_workers=1,
      workdir=str(tmp_path / 'run'), eval_episodes=0,
      task_kwargs={'curriculum': curriculum}, learner_overrides={'value_warmup_updates': 2})
  path = experiments.train(config, progress=False)
  rows = _rows(tmp_path / 'run' / 'learner.csv')
  # Each row logs the stage that the next rollout is collected on.
  assert [int(r['stage']) for r in rows] == [int(int(r['steps']) >= 384) for r in rows]
  assert {int(r['stage']) for r in rows} == {0, 1}
  assert [float(r['value_warmup']) for r in rows[:3]] == [1.0, 1.0, 0.0]
  state = torch.load(tmp_path / 'run' / 'checkpoint.pt', weights_only=True)
  assert state['run']['init_policy'] == policies.sha256(policies.resolve('walk_takeover'))
  walker = torch.load(path, weights_only=True)
  assert walker['metadata']['task'] == 'joystick'
  assert tuple(walker['network_config']['obs_keys']) == command.KEYS
  goto = torch.load(command.goto_file(path), weights_only=True)
  assert goto['metadata']['command'] == 'goal_velocity'
  for key, value in walker['state_dict'].items():
    torch.testing.assert_close(goto['state_dict'][key], value, rtol=0, atol=0)


def test_command_runs_on_the_joystick_only(tmp_path):
  config = experiments.TrainConfig(task='walk', agent='command', workdir=str(tmp_path))
  with pytest.raises(ValueError, match="runs on the tasks \\['joystick'\\]"):
    experiments.train(config, progress=False)
