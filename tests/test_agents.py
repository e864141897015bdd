"""The agent stack: loop semantics, advantages, learning, checkpoints, noise and policies."""

import functools
import os
import pickle

import dm_env
import numpy as np
import pytest
import torch

import locogen_suite
from agents import actors
from agents import adders
from agents import agent as agent_lib
from agents.utils import checkpointing
from agents import core
from agents.utils import counting
from agents import environment_loop
from agents.envs import environments
from agents import networks
from agents.learners import on_policy
from agents import policies
from agents.learners import ppo
from agents.learners import reinforce
from agents.envs import vector_env
import agents
from tests import fake_envs


class RecordingActor(core.Actor):
  """Acts with zeros and records every call."""

  def __init__(self):
    self.calls = []

  def select_action(self, observation):
    self.calls.append('select')
    return np.zeros((len(observation['t']), 1))

  def observe_first(self, timestep):
    self.calls.append('first')

  def observe(self, action, next_timestep):
    self.calls.append(('observe', tuple(next_timestep.step_type)))

  def update(self, wait=False):
    self.calls.append('update')


def test_loop_counts_episodes_and_steps_and_skips_reset_steps():
  actor, counter = RecordingActor(), counting.Counter()
  loop = environment_loop.EnvironmentLoop(fake_envs.CountingEnv(length=3), actor, counter)
  results = loop.run(num_episodes=2)
  assert [r['episode_return'] for r in results] == [6.0, 6.0]  # 1 + 2 + 3.
  assert [r['episode_length'] for r in results] == [3, 3]
  # The step after LAST only resets: it is observed but not counted as a step.
  assert counter.get_counts() == {'steps': 6, 'episodes': 2}
  assert actor.calls.count('first') == 1
  step_types = [c[1][0] for c in actor.calls if isinstance(c, tuple)]
  assert step_types == [1, 1, 2, 0, 1, 1, 2]  # MID MID LAST FIRST MID MID LAST.
  assert actor.calls.count('update') == actor.calls.count('select')


def test_loop_stops_after_num_steps():
  counter = counting.Counter()
  loop = environment_loop.EnvironmentLoop(fake_envs.CountingEnv(length=10), RecordingActor(),
                                          counter)
  assert loop.run(num_steps=4) == []
  assert counter.get_counts()['steps'] == 4
  with pytest.raises(ValueError):
    loop.run()


def test_adder_marks_termination_truncation_and_reset_steps():
  env = vector_env.batched(
      lambda i: fake_envs.CountingEnv(length=3, terminate_at=2 if i == 0 else None), 2)
  adder = adders.RolloutAdder(length=4)
  timestep = env.reset()
  adder.add_first(timestep)
  for _ in range(4):
    timestep = env.step(np.zeros((2, 1)))
    adder.add(np.zeros((2, 1)), timestep, {'observation': np.zeros((2, 1), np.float32),
                                           'log_prob': np.zeros(2, np.float32),
                                           'next_observation': timestep.observation})
  data = adder.rollout()
  # Env 0 terminates at step 2 (discount 0); env 1 truncates at step 3 (discount 1).
  np.testing.assert_array_equal(data['discount'][:, 0], [1, 0, 1, 1])
  np.testing.assert_array_equal(data['next_last'][:, 0], [0, 1, 0, 0])
  np.testing.assert_array_equal(data['discount'][:, 1], [1, 1, 1, 1])
  np.testing.assert_array_equal(data['next_last'][:, 1], [0, 0, 1, 0])
  # The step that follows a LAST only resets the environment.
  np.testing.assert_array_equal(data['valid'][:, 0], [1, 1, 0, 1])
  np.testing.assert_array_equal(data['valid'][:, 1], [1, 1, 1, 0])


def test_generalized_advantages_by_hand():
  t = lambda *v: torch.tensor(v, dtype=torch.float32)[:, None]
  rewards, values = t(1, 1, 1), t(0, 0, 0)
  # Truncation at the end: the final observation's value (5) is bootstrapped.
  advantages = on_policy.generalized_advantages(
      rewards, values, t(0, 0, 5), t(1, 1, 1), t(0, 0, 1), gamma=0.5, lam=1.0)
  np.testing.assert_allclose(advantages[:, 0], [2.375, 2.75, 3.5])
  # A termination (discount 0) bootstraps nothing.
  advantages = on_policy.generalized_advantages(
      rewards, values, t(0, 0, 5), t(1, 1, 0), t(0, 0, 1), gamma=0.5, lam=1.0)
  np.testing.assert_allclose(advantages[:, 0], [1.75, 1.5, 1.0])
  # An episode boundary after step 0 cuts the trace; lambda = 0 gives one-step TD errors.
  advantages = on_policy.generalized_advantages(
      rewards, t(1, 1, 1), t(2, 2, 2), t(1, 1, 1), t(1, 0, 0), gamma=0.5, lam=0.0)
  np.testing.assert_allclose(advantages[:, 0], [1.0, 1.0, 1.0])


def test_generalized_advantages_cut_the_trace_at_a_mid_batch_boundary():
  # An episode ends at t=1, inside the batch, by its time limit (discount 1); t=2 is the step that
  # only resets (reward 0). gamma = lambda = 0.5, so gamma * lambda = 0.25.
  t = lambda *v: torch.tensor(v, dtype=torch.float32)[:, None]
  rewards, values, next_values = t(1, 1, 0, 1), t(1, 2, 4, 0), t(2, 4, 0, 3)
  next_last = t(0, 1, 0, 0)
  # delta = r + gamma * discount * V(next) - V = [1, 1, -4, 2.5].
  advantages = on_policy.generalized_advantages(
      rewards, values, next_values, t(1, 1, 1, 1), next_last, gamma=0.5, lam=0.5)
  # A3 = 2.5; A2 = -4 + 0.25 * 2.5; A1 = 1, the trace cut (uncut: 0.15625); A0 = 1 + 0.25 * A1.
  np.testing.assert_allclose(advantages[:, 0], [1.25, 1.0, -3.375, 2.5])
  # The same boundary as a fall (discount 0): nothing is bootstrapped from V(next) = 4.
  advantages = on_policy.generalized_advantages(
      rewards, values, next_values, t(1, 0, 1, 1), next_last, gamma=0.5, lam=0.5)
  np.testing.assert_allclose(advantages[:, 0], [0.75, -1.0, -3.375, 2.5])


def test_batched_environment_workers_match_in_process():
  results = []
  for workers in (0, 2):
    with vector_env.batched(fake_envs.make_reach, 4, num_workers=workers) as env:
      timestep = env.reset()
      trace = [timestep.observation['state']]
      for i in range(25):
        timestep = env.step(np.full((4, 1), np.sin(i)))
        trace.append(timestep.observation['state'])
        trace.append(timestep.reward)
      results.append(trace)
      with pytest.raises(ValueError, match='shape'):
        env.step(np.zeros((3, 1)))
  for a, b in zip(*results):
    np.testing.assert_array_equal(a, b)


def _reach_network(**kwargs):
  return networks.NetworkConfig(obs_keys=('state',), obs_dim=2, action_dim=1, hidden=(32, 32),
                                **kwargs)


def _mean_return(policy, episodes=20):
  env, total = fake_envs.ReachEnv(seed=123), 0.0
  for _ in range(episodes):
    timestep = env.reset()
    while not timestep.last():
      timestep = env.step(policy(timestep))
      total += timestep.reward
  return total / episodes


def test_ppo_learns_reach_far_beyond_random():
  torch.manual_seed(0)
  random_return = _mean_return(lambda ts: np.random.uniform(-1, 1, 1))
  config = ppo.PPOConfig(rollout_length=32, num_epochs=4, num_minibatches=4,
                         learning_rate=1e-3, reward_scale=1.0, anneal_learning_rate=False)
  adder = adders.RolloutAdder(config.rollout_length)
  learner = ppo.PPOLearner(_reach_network(), adder, config)
  actor = actors.GaussianActor(networks.GaussianPolicy(learner.network_config), learner, adder)
  actor.update()

  class Agent(core.Actor):
    select_action, observe_first, observe = (actor.select_action, actor.observe_first,
                                             actor.observe)

    def update(self, wait=False):
      if adder.is_full():
        learner.step()
        actor.update()

  env = vector_env.batched(fake_envs.make_reach, 8)
  environment_loop.EnvironmentLoop(env, Agent()).run(num_steps=20_000)
  learned = policies.PolicyFunction(learner.policy, {})
  learned_return = _mean_return(learned)
  print(f'random {random_return:.2f} learned {learned_return:.2f}')
  # A random policy scores about 9.5 of 20; moving to the target and staying scores about 19.
  assert random_return < 11
  assert learned_return > 17, (random_return, learned_return)


def test_reinforce_learns_reach_far_beyond_random():
  torch.manual_seed(0)
  config = reinforce.ReinforceConfig(learning_rate=1e-2, batch_size=400)
  adder = adders.RolloutAdder(config.batch_size // 8)
  learner = reinforce.ReinforceLearner(_reach_network(), adder, config)
  actor = actors.GaussianActor(networks.GaussianPolicy(learner.network_config), learner, adder)
  actor.update()
  env = vector_env.batched(fake_envs.make_reach, 8)
  environment_loop.EnvironmentLoop(env, agent_lib.Agent(actor, learner, adder)).run(
      num_steps=10_000)
  assert learner.num_updates == 26
  # Random scores about 9.5 of 20; three seeds reached 17.6 to 18.5.
  assert _mean_return(policies.PolicyFunction(learner.policy, {})) > 15


def _learner():
  env = locogen_suite.load('locogen_ant', 'walk_pos_x')
  spec = env.observation_spec()
  keys = tuple(k for k in spec if k != 'command')
  config = networks.NetworkConfig(obs_keys=keys, obs_dim=networks.observation_size(spec, keys),
                                  action_dim=8, hidden=(16, 16))
  return ppo.PPOLearner(config, adders.RolloutAdder(4)), env


def test_checkpoint_round_trip(tmp_path):
  learner, _ = _learner()
  with torch.no_grad():
    learner.policy.log_std.fill_(-1.234)
    learner.policy.normalizer.mean.fill_(0.5)
  path = str(tmp_path / 'ckpt.pt')
  checkpointing.save({'learner': learner.save()}, path)
  restored, _ = _learner()
  restored.restore(checkpointing.load(path)['learner'])
  for a, b in zip(learner.save()['policy'].values(), restored.save()['policy'].values()):
    torch.testing.assert_close(a, b)
  assert not [f for f in os.listdir(tmp_path) if f.startswith('.tmp')]  # Nothing left behind.


def test_corrupt_and_mismatched_checkpoints_are_rejected(tmp_path):
  learner, _ = _learner()
  path = str(tmp_path / 'ckpt.pt')
  checkpointing.save({'learner': learner.save()}, path)
  data = open(path, 'rb').read()
  with open(path, 'wb') as f:
    f.write(data[:len(data) // 2])  # Truncated, as by a crash mid-write without the rename.
  with pytest.raises(checkpointing.CheckpointError, match='corrupt'):
    checkpointing.load(path)
  with open(path, 'wb') as f:
    f.write(b'not a checkpoint at all')
  with pytest.raises(checkpointing.CheckpointError):
    checkpointing.load(path)
  with pytest.raises(checkpointing.CheckpointError, match='No checkpoint'):
    checkpointing.load(str(tmp_path / 'missing.pt'))
  other = ppo.PPOLearner(networks.NetworkConfig(('state',), 2, 1, (8,)), adders.RolloutAdder(4))
  with pytest.raises(ValueError, match='network'):
    other.restore(learner.save())


class _Exploit:
  def __reduce__(self):
    return (os.system, ('touch /tmp/locogen_pwned',))


@pytest.mark.filterwarnings('ignore:Detected pickle protocol')
def test_checkpoints_are_never_unpickled(tmp_path):
  path = str(tmp_path / 'evil.pt')
  torch.save({'x': _Exploit()}, path, pickle_protocol=pickle.HIGHEST_PROTOCOL)
  if os.path.exists('/tmp/locogen_pwned'):
    os.remove('/tmp/locogen_pwned')
  with pytest.raises(checkpointing.CheckpointError):
    checkpointing.load(path)
  with pytest.raises(checkpointing.CheckpointError):
    agents.load_policy(path)
  assert not os.path.exists('/tmp/locogen_pwned')


def test_noise_is_on_in_training_and_off_in_evaluation():
  config = _reach_network(noise_obs=0.5, noise_hidden=0.5)
  noisy = networks.GaussianPolicy(config)
  clean = networks.GaussianPolicy(_reach_network())
  clean.load_state_dict(noisy.state_dict())
  obs = torch.randn(16, 2)
  noisy.train()
  assert not torch.allclose(noisy(obs), noisy(obs))
  noisy.eval()
  torch.testing.assert_close(noisy(obs), clean.eval()(obs))
  # load_policy's callable is deterministic: noise is off.
  function = policies.PolicyFunction(noisy, {})
  timestep = dm_env.restart({'state': np.array([0.3, -0.2])})
  np.testing.assert_array_equal(function(timestep), function(timestep))


def test_actor_samples_in_training_and_is_deterministic_when_asked():
  policy = networks.GaussianPolicy(_reach_network())
  obs = {'state': np.zeros((64, 2))}
  sampled = actors.GaussianActor(policy).select_action(obs)
  assert sampled.std() > 0.1
  greedy = actors.GaussianActor(policy, deterministic=True)
  np.testing.assert_array_equal(greedy.select_action(obs), greedy.select_action(obs))


@pytest.mark.parametrize('keys_task', ['walk_pos_x', 'goto'])
def test_load_policy_drives_walk_and_goto(tmp_path, keys_task):
  spec = locogen_suite.load('locogen_ant', keys_task).observation_spec()
  keys = tuple(k for k in spec if keys_task == 'goto' or k != 'command')
  config = networks.NetworkConfig(obs_keys=keys, obs_dim=networks.observation_size(spec, keys),
                                  action_dim=8, hidden=(16,))
  path = str(tmp_path / 'policy.pt')
  policies.save_policy(path, networks.GaussianPolicy(config), {'task': keys_task})
  policy = agents.load_policy(path)
  assert policy.metadata['task'] == keys_task
  for task in ('goto', 'walk_neg_y', 'walk'):
    env = locogen_suite.load('locogen_ant', task)
    timestep = env.reset()
    for _ in range(5):
      action = policy(timestep)
      assert action.shape == (8,) and action.dtype == np.float64
      assert np.all(np.abs(action) <= 1)
      timestep = env.step(action)


def test_load_policy_rejects_other_files(tmp_path):
  path = str(tmp_path / 'x.pt')
  checkpointing.save({'format': 'something-else'}, path)
  with pytest.raises(checkpointing.CheckpointError, match='not a locogen policy'):
    agents.load_policy(path)


def test_fast_sampling_log_prob_matches_torch_normal():
  policy = networks.GaussianPolicy(_reach_network())
  obs = torch.randn(32, 2)
  action, log_prob = policy.sample(obs)
  expected = policy.distribution(obs).log_prob(action).sum(-1)
  torch.testing.assert_close(log_prob, expected)


def test_worker_errors_reach_the_caller():
  factory = functools.partial(environments.make_environment, 'locogen_ant', 'walk_pos_x', {}, 0)
  with vector_env.batched(factory, 2, num_workers=1) as env:
    env.reset()
    with pytest.raises(ValueError, match='NaN'):
      env.step(np.full((2, 8), np.nan))
    env.reset()  # The worker survives the error.
    assert env.step(np.zeros((2, 8))).reward.shape == (2,)


def test_video_and_atomic_text(tmp_path):
  pytest.importorskip('imageio')
  from agents import episode  # pylint: disable=g-import-not-at-top
  from agents.utils import files  # pylint: disable=g-import-not-at-top
  if os.environ.get('MUJOCO_GL') == 'disable':
    pytest.skip('rendering is off (no libEGL)')
  path = str(tmp_path / 'episode.gif')
  episode.evaluate(lambda ts: np.zeros(8), 'goto', {'time_limit': 0.5}, episodes=1, video=path)
  assert os.path.getsize(path) > 1000
  files.write_text(str(tmp_path / 'a.json'), '{}')
  assert open(tmp_path / 'a.json').read() == '{}'
  assert oct(os.stat(tmp_path / 'a.json').st_mode & 0o777) != oct(0o600)
  assert not [f for f in os.listdir(tmp_path) if f.startswith('.tmp')]
