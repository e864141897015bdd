"""agents/utils/checkpointing.py: checkpoints round-trip, are never unpickled, refuse damage,
and hash their content."""

import hashlib
import os
import pickle
import shlex

import pytest
import torch

import agents
from agents import adders
from agents import networks
from agents.learners import ppo
from agents.utils import checkpointing
import locogen_suite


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
  """Unpickled, it creates the file at `marker`."""

  def __init__(self, marker):
    self.marker = marker

  def __reduce__(self):
    return (os.system, (f'touch {shlex.quote(self.marker)}',))


@pytest.mark.filterwarnings('ignore:Detected pickle protocol')
def test_checkpoints_are_never_unpickled(tmp_path):
  path, marker = str(tmp_path / 'evil.pt'), str(tmp_path / 'pwned')
  torch.save({'x': _Exploit(marker)}, path, pickle_protocol=pickle.HIGHEST_PROTOCOL)
  with pytest.raises(checkpointing.CheckpointError):
    checkpointing.load(path)
  with pytest.raises(checkpointing.CheckpointError):
    agents.load_policy(path)
  assert not os.path.exists(marker)


def test_content_hash_is_of_the_content_not_the_archive(tmp_path):
  state = {'weights': torch.arange(4.0), 'steps': 3, 'nested': [1.5, 'x', None, True]}
  a, b = str(tmp_path / 'a.pt'), str(tmp_path / 'b' / 'c.pt')
  checkpointing.save(state, a)
  checkpointing.save(state, b)
  assert hashlib.sha256(open(a, 'rb').read()).digest() == hashlib.sha256(
      open(b, 'rb').read()).digest()  # The archive no longer carries a temporary file's name.
  assert checkpointing.content_hash(state) != checkpointing.content_hash(
      dict(state, steps=3.0))  # 3 and 3.0 are different content.
  with pytest.raises(TypeError, match='Cannot store'):
    checkpointing.save({'x': object()}, a)


def _rewrite(path, change):
  """Rewrites the file at `path` with `change(state)` applied, keeping its stored hash and mark
  as they were: what a bit flip in a weight, or an edit by hand, leaves behind."""
  state = torch.load(path, weights_only=True)
  stored = {k: state.pop(k) for k in (checkpointing.MARK_KEY, checkpointing.HASH_KEY)}
  change(state)
  torch.save({checkpointing.MARK_KEY: stored[checkpointing.MARK_KEY], **state,
              checkpointing.HASH_KEY: stored[checkpointing.HASH_KEY]}, path)


@pytest.mark.parametrize('change', [
    lambda state: state['weights'].__setitem__(2, 2.5),  # One weight, one value.
    lambda state: state.__setitem__('steps', 4),
    lambda state: state['nested'].append(0),
    lambda state: state.__setitem__('extra', 1),
])
def test_a_changed_file_whose_hash_was_kept_is_refused(tmp_path, change):
  path = str(tmp_path / 'a.pt')
  checkpointing.save({'weights': torch.arange(4.0), 'steps': 3, 'nested': [1.5, 'x']}, path)
  _rewrite(path, lambda state: None)  # Rewritten unchanged, with its own hash: still loads.
  assert checkpointing.load(path)['steps'] == 3
  _rewrite(path, change)
  with pytest.raises(checkpointing.CheckpointError, match='does not match the SHA-256'):
    checkpointing.load(path)


def test_the_value_limit_admits_a_file_at_it_and_refuses_one_past_it(tmp_path):
  # A saved {'x': [...]} holds the mark and the hash beside it: 1 (the state) + 2 x 3 (its keys
  # and values) + the list's items.
  room = checkpointing.MAX_VALUES - 7
  path = str(tmp_path / 'values.pt')
  checkpointing.save({'x': [0] * room}, path)
  assert len(checkpointing.load(path)['x']) == room
  checkpointing.save({'x': [0] * (room + 1)}, path)
  with pytest.raises(checkpointing.CheckpointError, match='more than 100,000 values'):
    checkpointing.load(path)


def _nested(levels):
  value = [0]
  for _ in range(levels - 1):
    value = [value]
  return value


def test_the_depth_limit_admits_a_file_at_it_and_refuses_one_past_it(tmp_path):
  # The state is depth 0; its value 'x' of k nested lists puts the innermost at depth k.
  path = str(tmp_path / 'deep.pt')
  checkpointing.save({'x': _nested(checkpointing.MAX_DEPTH - 1)}, path)
  assert checkpointing.load(path)['x'] == _nested(checkpointing.MAX_DEPTH - 1)
  checkpointing.save({'x': _nested(checkpointing.MAX_DEPTH)}, path)
  with pytest.raises(checkpointing.CheckpointError, match='nest deeper than 100'):
    checkpointing.load(path)


def test_the_file_size_limit_admits_a_file_at_it_and_refuses_one_past_it(tmp_path):
  path = str(tmp_path / 'big.pt')
  with open(path, 'wb') as f:  # Sparse: nothing is written but the size.
    f.truncate(checkpointing.MAX_FILE_BYTES)
  assert len(checkpointing.read(path)) == checkpointing.MAX_FILE_BYTES
  with open(path, 'r+b') as f:
    f.truncate(checkpointing.MAX_FILE_BYTES + 1)
  with pytest.raises(checkpointing.CheckpointError, match='past the limit of 268,435,456'):
    checkpointing.read(path)


def _pickle_bytes(path):
  import zipfile  # pylint: disable=g-import-not-at-top
  return [i.file_size for i in zipfile.ZipFile(path).infolist()
          if i.filename.endswith('data.pkl')][0]


def test_the_pickle_limit_admits_a_pickle_at_it_and_refuses_one_past_it(tmp_path):
  path = str(tmp_path / 'text.pt')
  checkpointing.save({'s': 'x' * 1000}, path)
  overhead = _pickle_bytes(path) - 1000  # The keys, the mark and the hash around the string.
  checkpointing.save({'s': 'x' * (checkpointing.MAX_PICKLE_BYTES - overhead)}, path)
  assert _pickle_bytes(path) == checkpointing.MAX_PICKLE_BYTES
  assert len(checkpointing.load(path)['s']) == checkpointing.MAX_PICKLE_BYTES - overhead
  checkpointing.save({'s': 'x' * (checkpointing.MAX_PICKLE_BYTES - overhead + 1)}, path)
  with pytest.raises(checkpointing.CheckpointError, match='past the limit of 524,288'):
    checkpointing.load(path)


def test_the_record_limit_counts_the_archive_before_it_is_opened():
  # Central-directory headers alone: at the limit the count passes and the archive is then found corrupt;
  # one more and the count refuses it.
  # pylint: disable-next=protected-access
  at = checkpointing._ZIP_MAGIC + checkpointing._RECORD_MAGIC * checkpointing.MAX_RECORDS
  with pytest.raises(checkpointing.CheckpointError, match='is corrupt, truncated'):
    checkpointing.decode(at, 'crafted.pt')
  with pytest.raises(checkpointing.CheckpointError, match='10,001 records, past the limit'):
    checkpointing.decode(at + checkpointing._RECORD_MAGIC, 'crafted.pt')  # pylint: disable=protected-access


def test_the_tensor_limit_counts_each_tensor_by_its_shape(tmp_path):
  # A stride-0 view of one float: 4 bytes stored, MAX_FILE_BYTES counted (and hashed).
  path = str(tmp_path / 'view.pt')
  elements = checkpointing.MAX_FILE_BYTES // 4
  checkpointing.save({'x': torch.zeros(1).expand(elements)}, path)
  assert os.path.getsize(path) < 10_000
  assert checkpointing.load(path)['x'].shape == (elements,)
  checkpointing.save({'x': torch.zeros(1).expand(elements), 'y': torch.zeros(1)}, path)
  with pytest.raises(checkpointing.CheckpointError, match='past the limit of 268,435,456'):
    checkpointing.load(path)
