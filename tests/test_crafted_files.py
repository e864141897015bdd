"""Crafted files (issue 24): small on disk, they declare sizes that would exhaust memory or time.

Each must be refused quickly, with little memory, in one line naming the field and the limit.
They are loaded in a child process (one fork per file) whose address space is capped, so that a
regression fails the test with a MemoryError instead of calling the kernel's OOM killer.

The files are of several modules (checkpoints, policy files, start-state pools, logs), so the
probe over all of them stays here. The checks that need no probe are in the test files of the
modules that refuse them (tests/agents/policies/test_building.py and test_file_format.py,
tests/agents/utils/test_loggers.py, tests/locogen_suite/test_array_files.py and
test_locogen_ant_start_states.py), which craft their files with the helpers here.
"""

import io
import json
import os
import resource
import signal
import struct
import subprocess
import sys
import time
import zipfile
import zlib

import numpy as np
import pytest
import torch

from agents import policies
from agents.utils import checkpointing
from agents.utils import loggers
from locogen_suite import array_files
from locogen_suite import locogen_ant

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_WALK_POS_X = os.path.join(_REPO, 'agents', 'pretrained', 'walk_pos_x.pt')
_SECONDS = 2.0  # The bounds, for each file.
_PEAK_MB = 1024
_HEADROOM = 2 << 30  # Address space the child may add to what its imports took.
_CHUNK = 1 << 20


def _crc32_zeros(crc, count):
  """zlib.crc32 of `count` zero bytes following data whose CRC-32 is `crc`, in log(count) steps.

  A zero bit moves the register by a linear map over GF(2); 8 * count of them are that map to
  the power 8 * count, taken by squaring.
  """
  def apply(matrix, vector):
    result, bit = 0, 0
    while vector:
      if vector & 1:
        result ^= matrix[bit]
      vector, bit = vector >> 1, bit + 1
    return result
  matrix = [0xEDB88320] + [1 << i for i in range(31)]  # One zero bit, reflected CRC-32.
  register, bits = crc ^ 0xFFFFFFFF, 8 * count
  while bits:
    if bits & 1:
      register = apply(matrix, register)
    matrix = [apply(matrix, column) for column in matrix]
    bits >>= 1
  return register ^ 0xFFFFFFFF


def _deflated(prefix, zeros):
  """Raw deflate of `prefix` then `zeros` zero bytes, with no pass over the zeros.

  After a full flush the compressor starts afresh, so every 1 MiB chunk of zeros compresses to
  the same bytes: one compressed chunk, repeated.
  """
  compressor = zlib.compressobj(9, zlib.DEFLATED, -15)
  parts = [compressor.compress(prefix), compressor.flush(zlib.Z_FULL_FLUSH)]
  chunk = zlib.compressobj(9, zlib.DEFLATED, -15)
  whole, rest = divmod(zeros, _CHUNK)
  parts.append((chunk.compress(bytes(_CHUNK)) + chunk.flush(zlib.Z_FULL_FLUSH)) * whole)
  parts += [compressor.compress(bytes(rest)), compressor.flush()]
  return b''.join(parts)


def write_zip(path, members):
  """Writes a zip of deflated members [(name, prefix, zeros)]: `prefix`, then `zeros` zero bytes.

  As zipfile writes it, but in seconds for gigabytes of zeros (each member under 4 GiB).
  """
  central = []
  with open(path, 'wb') as f:
    for name, prefix, zeros in members:
      data, encoded = _deflated(prefix, zeros), name.encode()
      crc, size, offset = _crc32_zeros(zlib.crc32(prefix), zeros), len(prefix) + zeros, f.tell()
      f.write(struct.pack('<IHHHHHIIIHH', 0x04034b50, 20, 0, 8, 0, 0x21, crc, len(data), size,
                          len(encoded), 0) + encoded + data)
      central.append(struct.pack('<IHHHHHHIIIHHHHHII', 0x02014b50, 20, 20, 0, 8, 0, 0x21, crc,
                                 len(data), size, len(encoded), 0, 0, 0, 0, 0, offset) + encoded)
    start = f.tell()
    f.write(b''.join(central))
    f.write(struct.pack('<IHHHHIIH', 0x06054b50, 0, 0, len(central), len(central),
                        f.tell() - start, start, 0))


def npy_header(shape, dtype=np.float64):
  """The bytes of a .npy header (version 1.0) declaring `shape` of `dtype`."""
  buffer = io.BytesIO()
  np.lib.format.write_array_header_1_0(buffer, {
      'descr': np.lib.format.dtype_to_descr(np.dtype(dtype)), 'fortran_order': False,
      'shape': shape})
  return buffer.getvalue()


def write_zero_pool(path, states):
  """A valid savez_compressed-style pool of `states` zero states (unit quaternions they lack)."""
  write_zip(path, [(f'{key}.npy', npy_header((states, size)), states * size * 8)
                   for key, size in (('qpos', 15), ('qvel', 14))])


def _torch_archive(path, pickled, storages=()):
  """A torch.save archive whose data.pkl is `pickled` and whose storages hold zeros."""
  buffer = io.BytesIO()
  torch.save({}, buffer)
  template = zipfile.ZipFile(buffer)
  members = [(info.filename, pickled if info.filename.endswith('data.pkl') else
              template.read(info), 0) for info in template.infolist()]
  write_zip(path, members + [(f'archive/data/{i}', b'', size) for i, size in enumerate(storages)])


def _pickled_dict(value):
  """Pickle bytes (protocol 2) of a hashed checkpoint {'w': VALUE}, from VALUE's pickle bytes.

  The hash is not VALUE's: the old loader computed the real one first, so nothing gets as far as
  comparing them.
  """
  text = lambda s: b'X' + struct.pack('<I', len(s)) + s.encode()
  return (b'\x80\x02}(' + text(checkpointing.MARK_KEY) + b'K\x01' + text('w') + value +
          text(checkpointing.HASH_KEY) + text('0' * 64) + b'u.')


def _craft(folder):
  """{case: (loader, path)} of the crafted files, written into `folder`."""
  state = checkpointing.load(_WALK_POS_X)
  cases = {}

  # The policy: hidden [20000, 20000] declared, the stored weights small, a valid hash.
  wide = dict(state, network_config=dict(state['network_config'], hidden=[20000, 20000]))
  checkpointing.save(wide, os.path.join(folder, 'wide.pt'))
  cases['wide_network'] = ('policy', 'wide.pt')

  # A weight stored as a stride-0 view of 4 bytes that declares 100000 x 100000 (40 GB): any
  # copy (hashing makes one) allocates it. The hash is not valid: nothing gets as far as it.
  expanded = dict(state, state_dict=dict(state['state_dict']))
  expanded['state_dict']['mean.hidden.1.weight'] = torch.zeros(1).expand(100_000, 100_000)
  torch.save({checkpointing.MARK_KEY: 1, **expanded, checkpointing.HASH_KEY: '0' * 64},
             os.path.join(folder, 'expanded.pt'))
  cases['expanded_tensor'] = ('policy', 'expanded.pt')

  # A 1.2 MB archive whose deflated storage expands to 1 GiB of zeros, as torch reads it.
  numel = (1 << 30) // 4
  pickled = _pickled_dict(
      b'ctorch._utils\n_rebuild_tensor_v2\n((X\x07\x00\x00\x00storagectorch\nFloatStorage\n'
      b'X\x01\x00\x00\x000X\x03\x00\x00\x00cpuJ' + struct.pack('<i', numel) + b'tQK\x00J' +
      struct.pack('<i', numel) + b'\x85K\x01\x85\x89ccollections\nOrderedDict\n)RtR')
  _torch_archive(os.path.join(folder, 'deflated.pt'), pickled, [4 * numel])
  cases['deflated_archive'] = ('checkpoint', 'deflated.pt')

  # Ten lists of ten references to the list below, nine deep: 1e9 values to hash, in 221 bytes.
  laughs = b']q\x00'  # An empty list, memo 0; each level holds the one below and 9 references.
  for level in range(1, 10):
    laughs = b'](' + laughs + (b'h' + bytes([level - 1])) * 9 + b'eq' + bytes([level])
  _torch_archive(os.path.join(folder, 'laughs.pt'), _pickled_dict(laughs))
  cases['shared_references'] = ('checkpoint', 'laughs.pt')

  # A pickle of 1M references to one list, 2 MiB deflated to 2 kB: torch unpickles in Python.
  _torch_archive(os.path.join(folder, 'long.pt'),
                 _pickled_dict(b'](]q\x00' + b'h\x00' * (1 << 20) + b'e'))
  cases['long_pickle'] = ('checkpoint', 'long.pt')

  # 20000 empty records, each listed by zipfile and by torch's reader.
  with zipfile.ZipFile(os.path.join(folder, 'records.pt'), 'w') as archive:
    for i in range(20_000):
      archive.writestr(f'archive/{i}', b'')
  cases['many_records'] = ('checkpoint', 'records.pt')

  # Lists nested 5000 deep: hashing recurses.
  _torch_archive(os.path.join(folder, 'deep.pt'), _pickled_dict(b']' * 5000 + b'a' * 4999))
  cases['deep_nesting'] = ('checkpoint', 'deep.pt')

  # A sparse file past the size limit (nothing of it is on disk).
  with open(os.path.join(folder, 'big.pt'), 'wb') as f:
    f.write(b'PK\x03\x04')
    f.truncate(checkpointing.MAX_FILE_BYTES + 1)
  cases['large_checkpoint'] = ('checkpoint', 'big.pt')

  # The pool: 10M zero states, 2.3 MB compressed, 2.3 GB as arrays.
  write_zero_pool(os.path.join(folder, 'zeros.npz'), 10_000_000)
  cases['zero_pool'] = ('pool', 'zeros.npz')

  # A log whose second row is 20 MB of two-letter fields (7M strings if parsed).
  with open(os.path.join(folder, 'wide.csv'), 'w') as f:
    f.write('steps,x\n' + 'ab,' * 7_000_000 + '\n')
  cases['wide_log_row'] = ('log', 'wide.csv')

  # A sparse log past the size limit.
  with open(os.path.join(folder, 'big.csv'), 'w') as f:
    f.write('steps,x\n1,2\n')
    f.truncate(loggers.MAX_LOG_BYTES + 1)
  cases['large_log'] = ('log', 'big.csv')
  return {case: (kind, os.path.join(folder, name)) for case, (kind, name) in cases.items()}


_LOADERS = {'policy': policies.load_policy, 'checkpoint': checkpointing.load,
            'pool': array_files.load, 'start_states': locogen_ant.load_start_states,
            'log': lambda path: loggers.trim_csv(path, 1)}


def _timeout(signum, frame):
  del signum, frame
  raise TimeoutError('still loading after 60 s')


def probe(kind, path):
  """Loads one crafted file in a forked child; returns {seconds, peak_mb, error}."""
  read, write = os.pipe()
  pid = os.fork()
  if pid == 0:  # The child: capped address space, one load, a JSON line back.
    os.close(read)
    try:
      with open('/proc/self/status') as status:
        size = next(int(l.split()[1]) * 1024 for l in status if l.startswith('VmSize:'))
      resource.setrlimit(resource.RLIMIT_AS, (size + _HEADROOM, resource.RLIM_INFINITY))
      signal.signal(signal.SIGALRM, _timeout)
      signal.alarm(60)
      started = time.perf_counter()
      try:
        _LOADERS[kind](path)
        error = 'accepted'
      except Exception as e:  # pylint: disable=broad-except
        error = f'{type(e).__name__}: {e}'
      signal.alarm(0)
      result = {'seconds': time.perf_counter() - started, 'error': error[:2000],
                'peak_mb': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
      os.write(write, json.dumps(result).encode())
    finally:
      os._exit(0)
  os.close(write)
  with os.fdopen(read, 'rb') as f:
    reply = f.read()
  _, status = os.waitpid(pid, 0)
  return json.loads(reply) if reply else {'seconds': None, 'peak_mb': None,
                                          'error': f'child died (status {status})'}


def main(cases):
  """Prints {case: probe result} as JSON for `cases`, {case: [kind, path]} in JSON."""
  cases = json.loads(cases)
  print(json.dumps({case: dict(probe(kind, path), kind=kind, path=path)
                    for case, (kind, path) in cases.items()}))


@pytest.fixture(name='refusals', scope='module')
def _refusals(tmp_path_factory):
  cases = _craft(str(tmp_path_factory.mktemp('crafted')))
  # A fresh process, so that the children fork from one that has imported but not run torch.
  done = subprocess.run(
      [sys.executable, '-c', 'import sys; from tests import test_crafted_files as t; '
       't.main(sys.argv[1])', json.dumps(cases)], cwd=_REPO, capture_output=True, text=True,
      timeout=900, check=False)
  assert done.returncode == 0, done.stderr[-3000:]
  return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize('case, error, named', [
    ('wide_network', 'CheckpointError',
     ['network_config.hidden [20000, 20000]', f'{policies.MAX_PARAMETERS:,}', 'MAX_PARAMETERS']),
    ('expanded_tensor', 'CheckpointError',
     ["state_dict['mean.hidden.1.weight'] (shape (100000, 100000)) brings",
      f'{checkpointing.MAX_FILE_BYTES:,} bytes', 'MAX_FILE_BYTES']),
    ('deflated_archive', 'CheckpointError',
     ['its archive expands to', f'{checkpointing.MAX_FILE_BYTES:,} bytes', 'MAX_FILE_BYTES']),
    ('long_pickle', 'CheckpointError',
     ['its pickle (archive/data.pkl) is 2,097,', f'{checkpointing.MAX_PICKLE_BYTES:,}',
      'MAX_PICKLE_BYTES']),
    ('many_records', 'CheckpointError',
     ['holds up to 20,000 records', f'{checkpointing.MAX_RECORDS:,}', 'MAX_RECORDS']),
    ('shared_references', 'CheckpointError',
     [f'more than {checkpointing.MAX_VALUES:,} values', 'MAX_VALUES']),
    ('deep_nesting', 'CheckpointError', [f'deeper than {checkpointing.MAX_DEPTH}', 'MAX_DEPTH']),
    ('large_checkpoint', 'CheckpointError',
     ['the file holds', f'{checkpointing.MAX_FILE_BYTES:,} bytes', 'MAX_FILE_BYTES']),
    ('zero_pool', 'TooLarge',
     ["zeros.npz': qpos declares shape (10000000, 15)", f'{array_files.MAX_START_STATES:,} states',
      'MAX_START_STATES']),
    ('wide_log_row', 'ValueError',
     ['the row at line 2', f'{loggers.MAX_ROW_CHARS:,} characters', 'MAX_ROW_CHARS']),
    ('large_log', 'ValueError', [f'{loggers.MAX_LOG_BYTES:,}', 'MAX_LOG_BYTES']),
])
def test_crafted_files_are_refused_quickly_with_little_memory(refusals, case, error, named):
  result = refusals[case]
  assert result['error'].startswith(f'{error}: '), result
  message = result['error'][len(error) + 2:]
  assert '\n' not in message
  for words in named:
    assert words in message, (words, message)
  assert result['seconds'] < _SECONDS, result
  assert result['peak_mb'] < _PEAK_MB, result


def test_the_crafted_zip_members_are_what_numpy_and_zipfile_read(tmp_path):
  for count in (0, 5, 3 * _CHUNK + 7):
    assert _crc32_zeros(zlib.crc32(b'ab'), count) == zlib.crc32(bytes(count), zlib.crc32(b'ab'))
  path = str(tmp_path / 'pool.npz')
  write_zero_pool(path, 100_000)  # Several chunks and a remainder: 12 MB of qpos.
  with np.load(path) as pool:
    assert pool['qpos'].shape == (100_000, 15) and not pool['qpos'].any()
    assert pool['qvel'].shape == (100_000, 14) and not pool['qvel'].any()
