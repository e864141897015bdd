"""agents/envs/environments.py: the observations a task's policies see."""

import locogen_suite


def _env(seed=0, **kwargs):
  return locogen_suite.load('locogen_ant', 'joystick', task_kwargs=dict(kwargs, random=seed))


def test_its_policies_see_the_tilt_not_the_yaw():
  from agents.envs import environments  # pylint: disable=g-import-not-at-top
  facts = environments.task_facts('locogen_ant', 'joystick')
  keys = environments.observation_keys(facts, _env().observation_spec())
  assert 'torso_gravity' in keys and 'torso_orientation' not in keys and 'command' in keys
