"""agents/policies/file_format.py: policy files written and loaded: files damaged on disk, every
loaded field checked, references to primitives that stay in their folder (issue 9, items 5-7).
"""

import io
import os
import shutil
import warnings

import dm_env
import numpy as np
import pytest
import torch

import agents
from agents import networks
from agents import policies
from agents.policies import primitives
from agents.policies import selector
from agents.policies import steer
from agents.utils import checkpointing
import locogen_suite
from tests import helpers
from tests.agents.helpers import fixed_heading_policy as _policy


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


def test_too_many_references_are_refused_before_any_is_read(tmp_path):
  references = [{'task': f't{i}', 'path': 'x.pt', 'sha256': '0' * 64}
                for i in range(policies.MAX_PRIMITIVES + 1)]
  with pytest.raises(checkpointing.CheckpointError, match='at most 16 references'):
    policies.load_references(str(tmp_path / 'selector.pt'), references)


def test_a_fixed_heading_file_must_say_its_heading_and_read_a_command(tmp_path):
  policy = _policy()
  path = str(tmp_path / 'p.pt')
  policies.save(path, policies.GAUSSIAN, network_config=policy.config.to_dict(),
                state_dict=policy.state_dict(), metadata={'command': 'fixed_heading'})
  with pytest.raises(checkpointing.CheckpointError, match='lacks metadata.heading'):
    policies.load_policy(path)
  policies.save(path, policies.GAUSSIAN, network_config=policy.config.to_dict(),
                state_dict=policy.state_dict(),
                metadata={'command': 'fixed_heading', 'heading': float('nan')})
  with pytest.raises(checkpointing.CheckpointError, match='invalid metadata.heading'):
    policies.load_policy(path)


# ---------------------------------------------------------------------------------------------
# Corrupt files, unvalidated fields, references that leave their folder (issue 9).

@pytest.fixture(name='ant_spec', scope='module')
def _ant_spec():
  return locogen_suite.load('locogen_ant', 'walk_pos_x').observation_spec()


def _ant_policy(spec, seed=0, keys=None):
  keys = keys or tuple(k for k in spec if k != 'command')
  torch.manual_seed(seed)
  policy = networks.GaussianPolicy(networks.NetworkConfig(
      keys, networks.observation_size(spec, keys), 8, hidden=(16, 16)))
  with torch.no_grad():
    for p in policy.parameters():
      p.normal_(0, 0.5)
  return policy


def _observations(spec, n=4):
  random = np.random.RandomState(0)
  return [{k: random.randn(*s.shape) for k, s in spec.items()} for _ in range(n)]


def _actions(policy, observations):
  return np.stack([policy(dm_env.restart(o)) for o in observations])


def _one_line_error(path, load=policies.load_policy):
  with pytest.raises(checkpointing.CheckpointError) as error:
    load(path)
  assert '\n' not in str(error.value)
  return str(error.value)


def test_flipped_bits_and_zeroed_runs_never_load_with_changed_actions(tmp_path, ant_spec):
  path = str(tmp_path / 'policy.pt')
  policies.save_policy(path, _ant_policy(ant_spec), {'task': 'walk_pos_x'})
  original = open(path, 'rb').read()
  observations = _observations(ant_spec)
  expected = _actions(policies.load_policy(path), observations)
  random = np.random.RandomState(0)
  loaded = 0
  with warnings.catch_warnings():
    warnings.simplefilter('error')  # Damage never passes for an old file without a hash.
    for trial in range(300):
      data = bytearray(original)
      position = random.randint(len(data))
      if trial % 2:
        data[position] ^= 1 << random.randint(8)
      else:
        data[position:position + 16] = bytes(len(data[position:position + 16]))
      with open(path, 'wb') as f:
        f.write(bytes(data))
      try:
        policy = policies.load_policy(path)
      except checkpointing.CheckpointError as error:
        assert '\n' not in str(error)
        continue
      loaded += 1  # Only where the damage missed the content (zip bookkeeping torch ignores).
      np.testing.assert_array_equal(_actions(policy, observations), expected)
  assert loaded < 150


def test_empty_text_truncated_and_tampered_files_give_one_line(tmp_path, ant_spec):
  path = str(tmp_path / 'policy.pt')
  policies.save_policy(path, _ant_policy(ant_spec), {'task': 'walk_pos_x'})
  data = open(path, 'rb').read()
  for content, reason in [(b'', 'empty'), (b'{"not": "a policy"}\n', 'not a locogen'),
                          (data[:len(data) // 2], 'corrupt')]:
    with open(path, 'wb') as f:
      f.write(content)
    assert reason in _one_line_error(path)
    assert reason in _one_line_error(path, checkpointing.load)
  # Weights changed by hand, the file otherwise valid: the stored hash no longer matches.
  state = torch.load(io.BytesIO(data), weights_only=True)
  state['state_dict']['log_std'] += 1.0
  torch.save(state, path)
  assert 'does not match the SHA-256' in _one_line_error(path)


def test_files_without_a_hash_load_with_one_warning(tmp_path, ant_spec):
  path = str(tmp_path / 'old.pt')
  policy = _ant_policy(ant_spec)
  torch.save({'format': policies.FORMAT, 'version': policies.VERSION, 'kind': 'gaussian',
              'network_config': policy.config.to_dict(), 'state_dict': policy.state_dict(),
              'metadata': {}}, path)
  with pytest.warns(UserWarning, match='no content SHA-256'):
    old = policies.load_policy(path)
  with warnings.catch_warnings():
    warnings.simplefilter('error')
    policies.load_policy(path)  # Once per file.
  observations = _observations(ant_spec)
  np.testing.assert_array_equal(_actions(old, observations),
                                _actions(policies.PolicyFunction(policy, {}), observations))


@pytest.fixture(name='primitive_folder')
def _primitive_folder(tmp_path, ant_spec):
  folder = tmp_path / 'controllers'
  for i, task in enumerate(primitives.PRIMITIVE_TASKS):
    policies.save_policy(str(folder / f'{task}.pt'), _ant_policy(ant_spec, i), {'task': task})
  return folder


def _selector_state(primitive_folder, ant_spec):
  path = str(primitive_folder / 'selector.pt')
  keys = ('joint_angles', 'command')
  network = networks.NetworkConfig(keys, networks.observation_size(ant_spec, keys), 2, (8,))
  paths = policies.primitive_paths(str(primitive_folder), primitives.PRIMITIVE_TASKS)
  selector.save(path, selector.HybridPolicy(network, num_choices=5), paths, act_every=2)
  steer.save(str(primitive_folder / 'steer.pt'), paths, goal_radius=0.5)
  return path, checkpointing.load(path)


def _broken(path, state, **changes):
  state = dict(state, **changes)
  for key in [k for k, v in changes.items() if v is _DROP]:
    del state[key]
  checkpointing.save(state, path)
  return _one_line_error(path)


_DROP = object()


def test_every_loaded_field_is_checked_and_named(primitive_folder, ant_spec, tmp_path):
  path, state = _selector_state(primitive_folder, ant_spec)
  policies.load_policy(path)  # Valid as written.
  broken = str(primitive_folder / 'broken.pt')
  assert 'metadata' in _broken(broken, state, metadata=['a', 'list'])
  assert 'metadata' in _broken(broken, state, metadata=None)
  assert 'act_every' in _broken(broken, state, act_every=_DROP)
  assert 'act_every' in _broken(broken, state, act_every=0)
  assert 'act_every' in _broken(broken, state, act_every=1.5)
  assert 'network_config.num_choices' in _broken(
      broken, state, network_config=dict(state['network_config'], num_choices=1))
  assert 'network_config.obs_dim' in _broken(
      broken, state, network_config=dict(state['network_config'], obs_dim=-3))
  assert 'primitives[1].sha256' in _broken(
      broken, state, primitives=[state['primitives'][0], {'task': 'walk_neg_x', 'path': 'x.pt'}])
  # A selector that references a steer file (a controller, not a primitive).
  steer_reference = dict(state['primitives'][0], path='steer.pt',
                         sha256=policies.sha256(str(primitive_folder / 'steer.pt')))
  assert 'primitives[0]' in _broken(broken, state,
                                    primitives=[steer_reference] + state['primitives'][1:])

  steer_state = checkpointing.load(str(primitive_folder / 'steer.pt'))
  assert 'goal_radius' in _broken(broken, steer_state, goal_radius=_DROP)
  assert 'goal_radius' in _broken(broken, steer_state, goal_radius=float('nan'))
  assert 'goal_radius' in _broken(broken, steer_state, goal_radius='half a metre')

  gaussian = str(tmp_path / 'direction.pt')
  policies.save_policy(gaussian, _ant_policy(ant_spec), stop_at_goal=0.5)
  direction = checkpointing.load(gaussian)
  for radius in (float('nan'), -1.0, 'far'):
    assert 'metadata.stop_radius' in _broken(
        gaussian, direction, metadata=dict(direction['metadata'], stop_radius=radius))
  assert 'metadata.stop_radius' in _broken(gaussian, direction, metadata={'command': 'direction'})
  assert 'state_dict' in _broken(gaussian, direction, state_dict=_DROP)


def test_references_stay_in_their_folder_and_are_read_once(primitive_folder, ant_spec, tmp_path,
                                                            monkeypatch):
  path, state = _selector_state(primitive_folder, ant_spec)
  broken = str(primitive_folder / 'broken.pt')
  outside = tmp_path / 'outside.pt'
  outside.write_bytes((primitive_folder / 'walk_pos_x.pt').read_bytes())
  digest = policies.sha256(str(outside))
  os.symlink(str(outside), str(primitive_folder / 'link.pt'))
  for reference in (str(outside), '../outside.pt', '../../../../../../etc/passwd', 'link.pt'):
    primitive = dict(state['primitives'][0], path=reference, sha256=digest)
    message = _broken(broken, state, primitives=[primitive] + state['primitives'][1:])
    assert 'outside its folder, refused' in message, message

  # Hashed and loaded from one read: a file swapped after the check cannot be the one used.
  opened = []
  real_open = open

  def counting_open(file, *args, **kwargs):
    opened.append(os.path.basename(str(file)))
    return real_open(file, *args, **kwargs)
  monkeypatch.setattr('builtins.open', counting_open)
  policies.load_policy(path)
  monkeypatch.undo()
  assert sorted(opened) == sorted(['selector.pt'] +
                                  [f'{task}.pt' for task in primitives.PRIMITIVE_TASKS])


def test_saving_a_selector_copies_primitives_from_elsewhere_beside_it(primitive_folder, ant_spec,
                                                                      tmp_path):
  paths = policies.primitive_paths(str(primitive_folder), primitives.PRIMITIVE_TASKS)
  path = str(tmp_path / 'run' / 'steer.pt')
  steer.save(path, paths, goal_radius=0.5)
  references = checkpointing.load(path)['primitives']
  assert [r['path'] for r in references] == [f'{t}.pt' for t in primitives.PRIMITIVE_TASKS]
  for task in primitives.PRIMITIVE_TASKS:
    assert policies.sha256(str(tmp_path / 'run' / f'{task}.pt')) == policies.sha256(paths[task])
  policies.load_policy(path)


def test_sixteen_references_load_and_seventeen_are_refused(tmp_path):
  source = os.path.join(helpers.PRETRAINED, 'walk_pos_x.pt')
  primitive = str(tmp_path / 'walk_pos_x.pt')
  shutil.copy(source, primitive)
  references = [{'task': f't{i}', 'path': 'walk_pos_x.pt', 'sha256': policies.sha256(primitive)}
                for i in range(policies.MAX_PRIMITIVES + 1)]
  loaded = policies.load_references(str(tmp_path / 'selector.pt'),
                                    references[:policies.MAX_PRIMITIVES])
  assert len(loaded) == policies.MAX_PRIMITIVES
  with pytest.raises(checkpointing.CheckpointError, match='at most 16 references'):
    policies.load_references(str(tmp_path / 'selector.pt'), references)
