"""agents/methods/selector_environment.py: the selector's actions held for act_every steps."""

import numpy as np
import pytest

from agents import policies
from agents.methods import selector_environment
from agents.policies import primitives
import locogen_suite
from tests.agents.helpers import primitive_files_of_four_networks  # pylint: disable=unused-import


def _selector_env(primitive_files, act_every, **task_kwargs):
  stacked = primitives.StackedPrimitives.from_policies({t: policies.load_policy(p) for t, p in primitive_files.items()})
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs=dict(task_kwargs, random=0))
  return selector_environment.SelectorEnvironment(env, stacked, act_every), env, stacked


def test_selector_environment_holds_each_choice_for_act_every_steps(primitive_files):
  selector, inner, stacked = _selector_env(primitive_files, act_every=3)
  assert selector.action_spec().maximum.tolist() == [4.0, 1.0]
  timestep = selector.reset()
  # Replay the same choice by hand on a twin environment: the rewards must agree.
  twin = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  twin_step = twin.reset()
  for _ in range(4):
    timestep = selector.step(np.array([2.0, 0.6]))
    rewards = []
    for _ in range(3):
      twin_step = twin.step(0.6 * stacked.actions(twin_step.observation)[1])
      rewards.append(twin_step.reward)
    assert selector.control_steps == 3
    assert timestep.reward == pytest.approx(np.mean(rewards))
    np.testing.assert_allclose(timestep.observation['joint_angles'],
                               twin_step.observation['joint_angles'])
  assert inner.physics.data.time == pytest.approx(12 * inner.control_timestep())


def test_selector_environment_ends_inside_a_hold(primitive_files):
  selector, _, _ = _selector_env(primitive_files, act_every=4, time_limit=0.25)  # 5 steps.
  selector.reset()
  assert selector.step(np.array([0.0, 1.0])).mid() and selector.control_steps == 4
  last = selector.step(np.array([0.0, 1.0]))
  assert last.last() and selector.control_steps == 1
  assert selector.step(np.array([0.0, 1.0])).first()
