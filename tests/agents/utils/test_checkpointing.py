"""agents/utils/checkpointing.py: checkpoints round-trip, are never unpickled, refuse damage,
and hash their content."""

import hashlib
import io
import os
import pickle
import re
import shlex
import warnings
import zipfile

import numpy as np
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


def test_the_content_hash_is_the_documented_encoding():
  # Written out by hand: every stored hash was computed with this encoding, so a change to it
  # would refuse every committed file. Keys go by (type name, repr): 3, then 'a', 'b', 'c', 'd'.
  state = {'b': [1, (2.5,)], 'a': 's\ud800', 3: None, 'd': True,
           'c': torch.tensor([1.0, -2.0])}
  encoded = (b'D5:' + b'I3:' + b'BNone:' +
             b'S1:a' + b'S4:s\xed\xa0\x80' +  # A lone surrogate, kept (surrogatepass).
             b'S1:b' + b'L2:' + b'I1:' + b'U1:' + b'F0x1.4000000000000p+1:' +
             b'S1:c' + b'Ttorch.float32(2,):' + np.array([1.0, -2.0], '<f4').tobytes() +
             b'S1:d' + b'BTrue:')
  assert checkpointing.content_hash(state) == hashlib.sha256(encoded).hexdigest()


def test_save_refuses_what_is_not_a_state_and_the_reserved_keys():
  for state in ([1, 2], {checkpointing.HASH_KEY: 'x'}, {checkpointing.MARK_KEY: 1}):
    with pytest.raises(TypeError, match='A checkpoint is a dict without the keys'):
      checkpointing.save(state, 'unused.pt')


def _save_raw(path, state):
  """What torch.save alone writes: no mark, no hash, nothing checked."""
  torch.save(state, path)
  return path


@pytest.mark.parametrize('keys, refused', [
    ({checkpointing.HASH_KEY: None}, True),  # A hash without the mark that says it is there,
    ({checkpointing.MARK_KEY: 1}, True),  # the mark without its hash,
    ({checkpointing.MARK_KEY: 2}, True),  # a damaged mark,
    ({checkpointing.MARK_KEY: 1}, False),  # and what save writes, for contrast.
])
def test_the_mark_and_the_hash_come_together(tmp_path, keys, refused):
  state = {'steps': 3}
  stored = dict(keys)
  if checkpointing.HASH_KEY in stored or not refused:
    stored[checkpointing.HASH_KEY] = checkpointing.content_hash(state)
  path = _save_raw(str(tmp_path / 'marked.pt'), {**stored, **state})
  if refused:
    with pytest.raises(checkpointing.CheckpointError, match='its SHA-256 or the mark'):
      checkpointing.load(path)
  else:
    assert checkpointing.load(path) == state


def test_a_file_without_a_hash_loads_with_one_warning_that_names_the_caller(tmp_path):
  path = _save_raw(str(tmp_path / 'old.pt'), {'steps': 3})
  with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter('always')
    assert checkpointing.load(path) == {'steps': 3}
    assert checkpointing.load(path) == {'steps': 3}  # Warned once a path.
  assert len(caught) == 1 and 'has no content SHA-256' in str(caught[0].message)
  # stacklevel: the warning names load's caller, not the module that warns.
  assert os.path.basename(caught[0].filename) != 'checkpointing.py'


def test_a_file_saved_on_a_gpu_loads_on_the_cpu(tmp_path):
  # torch.save on a GPU records each storage's device; rewrite a CPU file's 'cpu' as 'cuda'.
  path = str(tmp_path / 'cpu.pt')
  checkpointing.save({'x': torch.arange(3.0)}, path)
  buffer = io.BytesIO()
  with zipfile.ZipFile(path) as source, zipfile.ZipFile(buffer, 'w') as copy:
    for name in source.namelist():
      data = source.read(name)
      if name.endswith('data.pkl'):
        assert data.count(b'X\x03\x00\x00\x00cpu') == 1
        data = data.replace(b'X\x03\x00\x00\x00cpu', b'X\x04\x00\x00\x00cuda')
      copy.writestr(name, data)
  state = checkpointing.decode(buffer.getvalue(), 'gpu.pt')
  assert state['x'].device.type == 'cpu' and state['x'].tolist() == [0.0, 1.0, 2.0]


def test_corrupt_files_say_what_failed(tmp_path):
  with pytest.raises(checkpointing.CheckpointError) as e:
    checkpointing.decode(checkpointing._ZIP_MAGIC + b'garbage', 'bad.pt')  # pylint: disable=protected-access
  assert "'bad.pt' is corrupt" in str(e.value)
  assert '(BadZipFile: File is not a zip file).' in str(e.value)
  path = _save_raw(str(tmp_path / 'object.pt'), {'x': _Exploit(str(tmp_path / 'pwned'))})
  try:
    torch.load(path, weights_only=True)
  except Exception as reason:  # pylint: disable=broad-except
    first_line = str(reason).strip().splitlines()[0][:200]
    kind = type(reason).__name__
  with pytest.raises(checkpointing.CheckpointError) as e:
    checkpointing.load(path)
  assert f'({kind}: {first_line}).' in str(e.value)


def test_the_archive_limit_admits_an_archive_that_expands_to_it(tmp_path, monkeypatch):
  # A deflated record of zeros declares far more than the file holds.
  buffer = io.BytesIO()
  with zipfile.ZipFile(buffer, 'w', zipfile.ZIP_DEFLATED) as archive:
    archive.writestr('zeros', bytes(10_000))
  monkeypatch.setattr(checkpointing, 'MAX_FILE_BYTES', 10_000)
  with pytest.raises(checkpointing.CheckpointError, match='is corrupt, truncated'):
    checkpointing.decode(buffer.getvalue(), 'crafted.pt')  # Past the limit check: not torch's.
  monkeypatch.setattr(checkpointing, 'MAX_FILE_BYTES', 9_999)
  with pytest.raises(checkpointing.CheckpointError, match=re.escape(
      "'crafted.pt': its archive expands to 10,000 bytes, past the limit of 9,999 bytes")):
    checkpointing.decode(buffer.getvalue(), 'crafted.pt')


def test_the_limits_name_the_file_and_what_passed_them(tmp_path):
  path = str(tmp_path / 'big.pt')
  with open(path, 'wb') as f:
    f.truncate(checkpointing.MAX_FILE_BYTES + 1)
  with pytest.raises(checkpointing.CheckpointError, match=re.escape(
      f'{path!r}: the file holds 268,435,457 bytes, past the limit')):
    checkpointing.load(path)
  path = str(tmp_path / 'view.pt')
  checkpointing.save({'x': torch.zeros(1).expand(checkpointing.MAX_FILE_BYTES // 4),
                      'y': torch.zeros(1)}, path)
  with pytest.raises(checkpointing.CheckpointError, match=re.escape(
      f'{path!r}: x (shape (67108864,)) brings its tensors to 268,435,460 bytes')):
    checkpointing.load(path)
  at = checkpointing._ZIP_MAGIC + checkpointing._RECORD_MAGIC * (checkpointing.MAX_RECORDS + 1)  # pylint: disable=protected-access
  with pytest.raises(checkpointing.CheckpointError, match="'crafted.pt': its archive holds"):
    checkpointing.decode(at, 'crafted.pt')


def _too_many(path, *keys):
  """Saves a state whose value at `keys` holds more than MAX_VALUES values; returns the error."""
  value = [0] * checkpointing.MAX_VALUES
  for key in reversed(keys):
    value = {key: value} if not isinstance(key, int) or key != 0 else [value]
  checkpointing.save(value if isinstance(value, dict) else {'list': value}, path)
  with pytest.raises(checkpointing.CheckpointError) as e:
    checkpointing.load(path)
  return str(e.value).split(' makes the file hold')[0].split(': ', 1)[1]


def test_an_error_names_the_value_that_passed_a_limit(tmp_path):
  path = str(tmp_path / 'values.pt')
  assert _too_many(path, 'net', 'layers') == "net['layers']"
  assert _too_many(path, 'net', 'a', 'b') == "net['a']['b']"
  assert _too_many(path, 7, 'w') == "7['w']"  # A key that is not a string, by its repr.
  assert _too_many(path, 'k' * 66, 'm' * 10) == 'k' * 66 + "['mmmmmmmmmm']"  # 80: in full.
  long = 'k' * 67 + "['mmmmmmmmmm']"  # 81: shortened to one readable line.
  assert _too_many(path, 'k' * 67, 'm' * 10) == long[:50] + '...' + long[-27:]
  checkpointing.save({i: 0 for i in range(checkpointing.MAX_VALUES // 2)}, path)
  with pytest.raises(checkpointing.CheckpointError, match=re.escape(
      f'{path!r}: the file makes the file hold more than')):
    checkpointing.load(path)  # The state itself.


def test_only_dense_cpu_tensors_are_accepted_keys_included(tmp_path):
  path = _save_raw(str(tmp_path / 'sparse.pt'), {'net': {'w': torch.eye(2).to_sparse()}})
  with pytest.raises(checkpointing.CheckpointError, match=re.escape(
      "net['w'] is a torch.sparse_coo tensor on cpu, not a dense one")):
    checkpointing.load(path)
  # A tensor can be a dict's key: it counts as one too.
  path = _save_raw(str(tmp_path / 'key.pt'), {
      'k': {torch.zeros(1).expand(checkpointing.MAX_FILE_BYTES // 4): 0}, 'y': torch.zeros(1)})
  with pytest.raises(checkpointing.CheckpointError, match='past the limit of 268,435,456'):
    checkpointing.load(path)


def test_an_empty_container_at_the_depth_limit_is_admitted(tmp_path):
  # Only containers that hold something are walked: [] at depth MAX_DEPTH adds nothing to walk.
  value = []
  for _ in range(checkpointing.MAX_DEPTH - 1):
    value = [value]
  path = str(tmp_path / 'deep.pt')
  checkpointing.save({'x': value}, path)
  assert checkpointing.load(path)['x'] == value


def test_the_checkpointer_saves_when_its_interval_has_passed_or_when_forced(tmp_path,
                                                                          monkeypatch):
  now = [1000.0]
  monkeypatch.setattr(checkpointing.time, 'monotonic', lambda: now[0])
  path = str(tmp_path / 'ckpt.pt')
  saved = iter(range(100))
  checkpointer = checkpointing.Checkpointer(path, lambda: {'step': next(saved)})
  assert checkpointer.path == path
  now[0] = 1059.9
  assert not checkpointer.maybe_save() and not os.path.exists(path)
  now[0] = 1060.0  # 60 s by default, and at 60 s exactly.
  assert checkpointer.maybe_save() and checkpointing.load(path) == {'step': 0}
  now[0] = 1119.9  # Counted from the last save.
  assert not checkpointer.maybe_save()
  assert checkpointer.maybe_save(force=True) and checkpointing.load(path) == {'step': 1}
  now[0] = 1179.8
  assert not checkpointer.maybe_save()
