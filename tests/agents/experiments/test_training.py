"""agents/experiments/training.py: what the methods' runs share: the learner overlapping the actor
(--overlap), random streams that a resumed run continues, --init_policy, the batched environment.
"""

import csv
import dataclasses
import functools
import os

import numpy as np
import pytest
import torch

from agents import experiments
from agents import networks
from agents import policies
from agents.envs import environments
from agents.envs import rollout_env
from agents.envs import vector_env
from agents.experiments import training
from agents.utils import checkpointing
import locogen_suite
from tests import helpers


def _config(workdir, **overrides):
  settings = dict(task='walk_pos_x', num_steps=3 * 8 * 16, num_envs=8, num_workers=1,
                  workdir=str(workdir), eval_episodes=0, overlap=True, hidden=(16, 16),
                  learner_overrides={'rollout_length': 16, 'num_epochs': 1})
  settings.update(overrides)
  return experiments.TrainConfig(**settings)


def _rows(path):
  with open(path) as f:
    return list(csv.DictReader(f))


def test_an_overlapped_run_learns_from_every_rollout_and_saves_after_the_last(tmp_path):
  path = experiments.train(_config(tmp_path / 'run'), progress=False)
  rows = _rows(tmp_path / 'run' / 'learner.csv')
  # Three rollouts of 8 x 16 steps: three updates, the last one waited for before the save.
  assert [int(r['learner_updates']) for r in rows] == [1, 2, 3]
  state = torch.load(tmp_path / 'run' / 'checkpoint.pt', weights_only=True)
  assert state['learner']['num_updates'] == 3
  assert policies.load_policy(path) is not None


def test_an_overlapped_run_is_the_same_twice(tmp_path):
  first = experiments.train(_config(tmp_path / 'a'), progress=False)
  second = experiments.train(_config(tmp_path / 'b'), progress=False)
  one, two = (torch.load(p, weights_only=True) for p in (first, second))
  for key in one['state_dict']:
    torch.testing.assert_close(one['state_dict'][key], two['state_dict'][key], rtol=0, atol=0)


@pytest.mark.parametrize('noise', [{'noise_obs': 0.1}, {'noise_hidden': 0.1}])
def test_overlap_refuses_injected_noise(tmp_path, noise):
  with pytest.raises(ValueError, match='--overlap cannot inject'):
    experiments.train(_config(tmp_path / 'run', **noise), progress=False)
  assert not os.path.exists(tmp_path / 'run' / 'policy.pt')


@pytest.mark.parametrize('agent,task', [('sac', 'walk_pos_x'), ('selector', 'goto')])
def test_overlap_is_refused_by_agents_that_cannot_overlap(tmp_path, agent, task):
  with pytest.raises(ValueError, match='--overlap is for the on-policy agents .*ppo'):
    experiments.train(_config(tmp_path / 'run', agent=agent, task=task), progress=False)
  assert not os.path.exists(tmp_path / 'run')


# ---------------------------------------------------------------------------------------------
# Random streams on resume (issue 9, item 4).

def test_a_resumed_run_continues_the_random_streams(tmp_path, monkeypatch):
  # Environments and torch are reseeded from --seed on every start; a resumed run must not
  # replay the first episodes and samples.
  starts, torch_states = [], []
  reset = vector_env.BatchedEnvironment.reset
  monkeypatch.setattr(vector_env.BatchedEnvironment, 'reset',
                      lambda self: starts.append(reset(self)) or starts[-1])
  sample = networks.GaussianPolicy.sample
  monkeypatch.setattr(networks.GaussianPolicy, 'sample',
                      lambda self, obs: torch_states.append(torch.get_rng_state()) or
                      sample(self, obs))
  workdir = str(tmp_path / 'run')
  config = experiments.TrainConfig(task='walk_pos_x', num_envs=2, num_workers=0, num_steps=300,
                                  hidden=(16, 16), workdir=workdir, eval_episodes=0)
  experiments.train(config, progress=False)
  first_start, first_torch = starts[0].observation['joint_angles'], torch_states[0]
  starts.clear(), torch_states.clear()
  saved = checkpointing.load(os.path.join(workdir, 'checkpoint.pt'))['random']
  experiments.train(experiments.TrainConfig(**dict(vars(config), resume=True, num_steps=600)),
                   progress=False)
  resumed_start = starts[0].observation['joint_angles']
  assert not np.array_equal(resumed_start, first_start)
  # torch continues from the saved state, not from --seed.
  assert torch.equal(torch_states[0], saved['torch'])
  assert not torch.equal(torch_states[0], first_torch)
  # Environment 0 continues its saved stream: a fresh one set to it draws the same start.
  env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 0})
  stream = saved['environments'][0][0]
  env.task.random.set_state(('MT19937', stream['keys'].numpy().astype(np.uint32),
                             stream['position'], stream['has_gauss'], stream['cached_gaussian']))
  np.testing.assert_array_equal(env.reset().observation['joint_angles'], resumed_start[0])


# ---------------------------------------------------------------------------------------------
# --init_policy and --init_log_std.

# The primitives of plain networks, each PPO on its own task: what --init_policy fine-tunes on
# that task (the committed ones are one network behind FixedHeading: agents/methods/takeover.py).
PLAIN_PRIMITIVES = os.path.join(helpers.PRETRAINED, 'before_takeover')


def test_init_policy_starts_from_the_files_network_and_refuses_another():
  import torch  # pylint: disable=g-import-not-at-top
  from agents import networks  # pylint: disable=g-import-not-at-top
  from agents.experiments import training  # pylint: disable=g-import-not-at-top
  path = os.path.join(PLAIN_PRIMITIVES, 'walk_neg_x.pt')
  source = policies.load_policy(path).policy
  fresh = networks.GaussianPolicy(source.config)
  digest = training.initialize_policy(fresh, path)
  assert digest == policies.sha256(path)
  for key, value in source.state_dict().items():
    assert torch.equal(fresh.state_dict()[key], value), key
  other = networks.GaussianPolicy(dataclasses.replace(source.config, hidden=(16, 16)))
  with pytest.raises(ValueError, match='has the network'):
    training.initialize_policy(other, path)


def test_init_policy_widens_the_first_layer_for_observations_added_after_the_files():
  # walk_takeover, warm-started onto a rough task that it sees through a height scan.
  path = helpers.PRETRAINED + '/walk_takeover.pt'
  source = policies.network_of(policies.load_policy(path))
  wide_config = dataclasses.replace(source.config, obs_keys=source.config.obs_keys + (
      'height_scan',), obs_dim=source.config.obs_dim + 49)
  wide = networks.GaussianPolicy(wide_config)
  training.initialize_policy(wide, path)
  old = source.config.obs_dim
  first = wide.mean.hidden[0].weight
  assert torch.equal(first[:, :old], source.mean.hidden[0].weight)
  assert torch.equal(first[:, old:], torch.zeros(first.shape[0], 49))
  assert torch.equal(wide.normalizer.mean[old:], torch.zeros(49, dtype=torch.float64))
  assert torch.equal(wide.normalizer.var[old:], torch.ones(49, dtype=torch.float64))
  for key, value in source.state_dict().items():
    if key not in ('mean.hidden.0.weight', 'normalizer.mean', 'normalizer.var'):
      assert torch.equal(wide.state_dict()[key], value), key
  # The widened network acts as the file's, whatever the scan says.
  obs = torch.randn(5, old, dtype=torch.float32)
  scan = 3 * torch.randn(5, 49, dtype=torch.float32)
  with torch.no_grad():
    torch.testing.assert_close(wide(torch.cat([obs, scan], 1)), source(obs), rtol=0, atol=1e-6)
  assert training.widens(source.config, wide_config)
  for other in (dataclasses.replace(wide_config, hidden=(32, 32)),
                dataclasses.replace(wide_config, obs_keys=('height_scan',) +
                                    source.config.obs_keys)):
    assert not training.widens(source.config, other)
    with pytest.raises(ValueError, match='only add observations after'):
      training.initialize_policy(networks.GaussianPolicy(other), path)


def test_init_log_std_resets_only_the_exploration():
  import torch  # pylint: disable=g-import-not-at-top
  from agents import networks  # pylint: disable=g-import-not-at-top
  from agents.experiments import training  # pylint: disable=g-import-not-at-top
  path = os.path.join(PLAIN_PRIMITIVES, 'walk_pos_y.pt')
  source = policies.load_policy(path).policy
  fresh = networks.GaussianPolicy(source.config)
  training.initialize_policy(fresh, path, log_std=-1.0)
  assert torch.equal(fresh.log_std, torch.full_like(fresh.log_std, -1.0))
  assert not torch.equal(source.log_std, fresh.log_std)
  for key, value in source.state_dict().items():
    if key != 'log_std':
      assert torch.equal(fresh.state_dict()[key], value), key


# ---------------------------------------------------------------------------------------------
# The batched environment of a run.

def _factory(task, **kwargs):
  return functools.partial(environments.make_environment, 'locogen_ant', task, kwargs, 3)


def test_training_batches_its_own_task_where_it_can(monkeypatch):
  config = experiments.TrainConfig(task='walk_pos_x', num_envs=2, num_workers=0)
  expected = (rollout_env.RolloutEnvironment if rollout_env.mujoco_batch is not None else
              vector_env.BatchedEnvironment)
  with training.batched_environment(config) as environment:
    assert type(environment) is expected  # pylint: disable=unidiomatic-typecheck
  pushes = experiments.TrainConfig(task='joystick', num_envs=2, num_workers=0,
                                  task_kwargs={'push_speed': 0.5})
  with training.batched_environment(pushes) as environment:
    assert type(environment) is expected  # pylint: disable=unidiomatic-typecheck
  # A method's own factory keeps the worker processes.
  with training.batched_environment(config, _factory('walk_pos_x')) as environment:
    assert type(environment) is vector_env.BatchedEnvironment  # pylint: disable=unidiomatic-typecheck
  # Without mujoco.batch (MuJoCo before 3.17), the run falls back.
  monkeypatch.setattr(rollout_env, 'mujoco_batch', None)
  assert 'no mujoco.batch' in rollout_env.unsupported(_factory('walk')(0))
  with training.batched_environment(config) as environment:
    assert type(environment) is vector_env.BatchedEnvironment  # pylint: disable=unidiomatic-typecheck
