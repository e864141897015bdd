"""agents/planning/labels.py and Planner.improve: labels planned afresh from each state, seeded by
a network, the same wherever they are collected (issue 21)."""

import dataclasses

import numpy as np
import pytest
import torch

from agents import networks
from agents.planning import labels
from agents.planning import planner as planner_lib
import locogen_suite

_TINY = labels.LabelConfig(num_samples=8, horizon=0.3, episode_steps=6, jump_every=0.1)


def _network(seed=0):
  torch.manual_seed(seed)
  return networks.GaussianPolicy(networks.NetworkConfig(
      obs_keys=('joint_angles', 'joint_velocities', 'torso_height', 'torso_gravity',
                'torso_velocity', 'torso_angular_velocity', 'command'), obs_dim=28,
      action_dim=8, hidden=(16, 16), activation='tanh'))


def _planner(env, proposal, **options):
  config = planner_lib.make_config(method='mppi', num_samples=8, horizon=0.3, nthread=1,
                                   **options)
  return planner_lib.Planner(env.physics, env.task, env.control_timestep(), config, proposal)


def _walking_env():
  env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 0})
  env.reset()
  return env


def test_improve_without_noise_returns_the_proposals_plan():
  env = _walking_env()
  actions = np.linspace(-0.5, 0.5, 8)
  planner = _planner(env, lambda observation: actions, noise=0.0)
  plan = planner.improve(env.physics, rng=np.random.default_rng(0))
  np.testing.assert_allclose(plan, np.tile(actions, (planner.steps, 1)))
  planner.close()


def test_improve_is_a_function_of_the_state_and_its_seed_alone():
  env = _walking_env()
  planner = _planner(env, lambda observation: np.full(8, 0.2))
  first = planner.improve(env.physics, rng=np.random.default_rng(7))
  # Another plan in between leaves nothing behind: the same state and seed, the same plan.
  env.step(np.ones(8))
  planner.improve(env.physics, rng=np.random.default_rng(8))
  moved = planner.improve(env.physics, rng=np.random.default_rng(7))
  assert not np.allclose(moved, first)  # From the new state, another plan.
  env2 = _walking_env()
  again = planner.improve(env2.physics, rng=np.random.default_rng(7))
  np.testing.assert_array_equal(again, first)
  planner.close()


def test_improve_needs_a_proposal():
  env = _walking_env()
  planner = _planner(env, None)
  with pytest.raises(ValueError, match='needs a proposal'):
    planner.improve(env.physics)
  planner.close()


@pytest.mark.parametrize('change, message', [
    (dict(num_samples=0), 'num_samples'), (dict(noise=-1.0), 'noise'),
    (dict(episode_steps=0), 'episode_steps'), (dict(stop_chance=2.0), 'stop_chance'),
    (dict(jump_distance=(3.0, 1.0)), 'jump_distance')])
def test_label_config_refuses_bad_settings(change, message):
  with pytest.raises(ValueError, match=message):
    dataclasses.replace(_TINY, **change).validate()


def test_the_same_episodes_give_the_same_labels_in_any_split():
  network = _network()
  state = network.state_dict()
  collector = labels.Collector(network.config, _TINY, seed=3, slow_distance=1.0, nthread=1)
  whole = collector.collect(state, [0, 1, 2])
  again = labels.merge([collector.collect(state, [0]), collector.collect(state, [1, 2])])
  for key in ('inputs', 'labels', 'actions'):
    np.testing.assert_array_equal(whole[key], again[key], err_msg=key)
  assert whole['inputs'].shape == (whole['steps'], 28) and whole['labels'].shape[1] == 8
  assert whole['jumps'] > 0  # Goal jumps happened (about one in two steps at jump_every=0.1).
  assert np.all(np.abs(whole['labels']) <= 1)
  # The inputs are what GoalVelocity hands the network: commands of length at most 1.
  assert np.all(np.linalg.norm(whole['inputs'][:, -2:], axis=1) <= 1 + 1e-6)
  # Another network, other labels: a label depends on the network that seeds the plan.
  other = collector.collect(_network(seed=1).state_dict(), [0])
  assert not np.array_equal(other['labels'], whole['labels'][:len(other['labels'])])


def test_ray_actors_give_the_labels_of_local_collection():
  ray = pytest.importorskip('ray', reason="Ray is not installed (pip install -e '.[distributed]')")
  network = _network()
  # Two rollout threads here, one per actor there: the same labels.
  local = labels.LocalCollectors(network.config, _TINY, 3, 1.0, nthread=2)
  expected = local.collect(network.state_dict(), [0, 1, 2])
  ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
  try:
    remote = labels.RayCollectors(network.config, _TINY, 3, 1.0, num_actors=2)
    got = remote.collect(network.state_dict(), [0, 1, 2])
    remote.close()
  finally:
    ray.shutdown()
  for key in ('inputs', 'labels', 'actions'):
    np.testing.assert_array_equal(got[key], expected[key], err_msg=key)
  assert got['steps'] == expected['steps']


@pytest.mark.parametrize('field, value', [
    ('episode_steps', 1), ('jump_every', 0.0), ('stop_chance', 0.0), ('stop_chance', 1.0),
    ('jump_distance', (0.0, 0.0)), ('jump_distance', (2.0, 2.0)),
])
def test_a_label_config_at_each_limit_is_valid(field, value):
  labels.LabelConfig(**{field: value}).validate()


@pytest.mark.parametrize('field, value', [
    ('episode_steps', 0), ('jump_every', -0.1), ('stop_chance', -0.01), ('stop_chance', 1.01),
    ('jump_distance', (-0.1, 1.0)), ('jump_distance', (2.0, 1.9)),
    # The planner's own limits, checked through it.
    ('temperature', 0.0), ('iterations', 0), ('num_samples', 0), ('horizon', 0.0),
    ('noise', -0.1),
])
def test_a_label_config_past_a_limit_is_refused(field, value):
  with pytest.raises(ValueError):
    labels.LabelConfig(**{field: value}).validate()
