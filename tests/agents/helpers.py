"""What test files in several folders of tests/agents share (and the start-state tests of
tests/locogen_suite): small networks and policies, primitive files, a recorded start-state pool,
replay transitions, and the one-thread fixture of the replay and SAC tests.

The two `primitive_files` fixtures keep the name they had in the files they came from: a test file
imports the one it uses.
"""

import numpy as np
import pytest
import torch

from agents import networks
from agents import policies
from agents.tools import start_states
from agents.adders import replay
from agents.envs import observations
from agents.methods import takeover
from agents.policies import primitives
import locogen_suite
from locogen_suite import start_states as start_state_pools
from tests import fake_envs
from tests import helpers

RECORDED = ('walk_pos_x', 'walk_neg_y')  # The primitives that pool_file records.


# ---------------------------------------------------------------------------------------------
# The reach task (tests/fake_envs.py).

def random_rollout(obs_dim, action_dim, steps=4, envs=2, seed=0):
  """A rollout as adders.RolloutAdder hands it to an on-policy learner: random observations
  ('state'), actions, old log-probs and rewards in [0, 1], every step valid, none the last."""
  rng = np.random.RandomState(seed)
  return {'observation': rng.normal(size=(steps, envs, obs_dim)).astype(np.float32),
          'action': rng.normal(size=(steps, envs, action_dim)).astype(np.float32),
          'log_prob': rng.normal(size=(steps, envs)).astype(np.float32),
          'reward': rng.uniform(size=(steps, envs)).astype(np.float32),
          'discount': np.ones((steps, envs), np.float32),
          'next_last': np.zeros((steps, envs), np.float32),
          'valid': np.ones((steps, envs), np.float32),
          'bootstrap_observation': {'state': rng.normal(size=(envs, obs_dim)).astype(np.float32)}}


def reach_network(**kwargs):
  """The network of a policy for fake_envs.ReachEnv."""
  return networks.NetworkConfig(obs_keys=('state',), obs_dim=2, action_dim=1, hidden=(32, 32),
                                **kwargs)


def mean_return(policy, episodes=20):
  """The mean return of `policy` over `episodes` of ReachEnv(seed=123)."""
  env, total = fake_envs.ReachEnv(seed=123), 0.0
  for _ in range(episodes):
    timestep = env.reset()
    while not timestep.last():
      timestep = env.step(policy(timestep))
      total += timestep.reward
  return total / episodes


# ---------------------------------------------------------------------------------------------
# Ant policies, and primitive files: four networks, or one behind FixedHeading.

def ant_policy(seed, hidden=(16, 16)):
  """A walk_pos_x PolicyFunction of random weights and normaliser, drawn from `seed`."""
  env = locogen_suite.load('locogen_ant', 'walk_pos_x')
  spec = env.observation_spec()
  keys = tuple(k for k in spec if k != 'command')
  torch.manual_seed(seed)
  policy = networks.GaussianPolicy(networks.NetworkConfig(
      keys, networks.observation_size(spec, keys), 8, hidden=hidden))
  with torch.no_grad():  # Non-trivial weights and normaliser, so stacking errors would show.
    for p in policy.mean.parameters():
      p.normal_(0, 0.5)
    policy.normalizer.mean.normal_(0, 1)
    policy.normalizer.var.uniform_(0.5, 2)
  return policies.PolicyFunction(policy, {})


@pytest.fixture(name='primitive_files')
def primitive_files_of_four_networks(tmp_path):
  """{task: path} of four primitive files, each a network of its own (ant_policy)."""
  folder = tmp_path / 'primitives'
  for i, task in enumerate(primitives.PRIMITIVE_TASKS):
    policies.save_policy(str(folder / f'{task}.pt'), ant_policy(i).policy, {'task': task})
  return policies.primitive_paths(str(folder), primitives.PRIMITIVE_TASKS)


def fixed_heading_policy(seed=0):
  """A GaussianPolicy that reads takeover.KEYS, as FixedHeading primitives do."""
  torch.manual_seed(seed)
  spec = locogen_suite.load('locogen_ant', 'walk').observation_spec()
  network = networks.NetworkConfig(obs_keys=takeover.KEYS,
                                   obs_dim=observations.size(spec, takeover.KEYS), action_dim=8,
                                   hidden=(16, 16), activation='tanh')
  policy = networks.GaussianPolicy(network)
  with torch.no_grad():  # A normaliser that is not the identity, as a trained one.
    policy.normalizer.mean.normal_()
    policy.normalizer.var.uniform_(0.5, 2.0)
  return policy


@pytest.fixture(name='primitive_files', scope='module')
def primitive_files_of_one_network(tmp_path_factory):
  """{task: path} of the four FixedHeading files of one network (fixed_heading_policy)."""
  folder = tmp_path_factory.mktemp('primitives')
  policy = fixed_heading_policy()
  paths = {}
  for task, heading in locogen_suite.HEADINGS.items():
    paths[task] = str(folder / f'{task}.pt')
    policies.save_fixed_heading(paths[task], policy, heading, {'task': task})
  return paths


# ---------------------------------------------------------------------------------------------
# A start-state pool.

@pytest.fixture(scope='module')
def pool_file(tmp_path_factory):
  """A small pool recorded from two primitives, and the path it was saved to."""
  paths = policies.primitive_paths(helpers.PRETRAINED, RECORDED)
  pool = start_states.record(paths, episodes=2, seconds=2.0, per_episode=3, min_speed=1.0,
                             progress=lambda line: None)
  path = str(tmp_path_factory.mktemp('pool') / 'pool.npz')
  start_state_pools.save(path, pool)
  return path, pool


@pytest.fixture(autouse=True)
def one_thread():
  """Tiny networks gain nothing from threads, whose waits grow long when the cores are busy.
  Autouse in every test module that imports it."""
  threads = torch.get_num_threads()
  torch.set_num_threads(1)
  yield
  torch.set_num_threads(threads)


def transitions(values, observation_size=2, action_size=1):
  """Replay transitions whose every field holds `values` (one per row), so rows can be told
  apart."""
  values = np.asarray(values, np.float32)
  return replay.Transitions(
      observation=np.repeat(values[:, None], observation_size, 1),
      action=np.repeat(values[:, None], action_size, 1), reward=values, discount=values,
      next_observation=np.repeat(values[:, None], observation_size, 1) + 1)
