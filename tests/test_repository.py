"""What the committed files hold: no path of the machine they were made on.

A record (a results JSON, a policy file's metadata, a benchmark's output) names files relative
to the repository, so that it reads the same on every checkout. Every tracked file is searched,
policy files included (torch.save stores their strings as they are), for the folders of a home or
a work area and for this checkout's own absolute path. Example paths in /tmp, which exists on
every machine, are documentation and stay allowed.
"""

import os
import re
import shutil
import subprocess

import pytest

from tests import helpers

_REPO = os.path.realpath(helpers.REPO)
# The start of an absolute path into a home or a work area: a slash, one of these, a slash, at the
# start of a token (so not runs/work/ nor https://host/home/). Spelled without its slashes here,
# since this file is searched too.
_MACHINE_ROOTS = ('home', 'Users', 'root', 'work')
_BOUNDARY = rb'(?<![\w.~-])'


def _machine_path(checkout):
  roots = b'|'.join(root.encode() for root in _MACHINE_ROOTS)
  return re.compile(_BOUNDARY + rb'(?:/(?:' + roots + rb')/|' + re.escape(checkout.encode())
                    + rb'/)')


def _tracked_files():
  if shutil.which('git') is None or not os.path.exists(os.path.join(_REPO, '.git')):
    pytest.skip('not a git checkout')
  listed = subprocess.run(['git', 'ls-files', '-z'], cwd=_REPO, capture_output=True, check=True)
  return [name for name in listed.stdout.decode().split('\0') if name]


def _machine_paths(pattern, names):
  """['FILE:LINE: the match', ...] for the machine paths in the files `names` (in _REPO)."""
  found = []
  for name in names:
    path = os.path.join(_REPO, name)
    if os.path.islink(path) or not os.path.isfile(path):  # A link or a file being moved.
      continue
    with open(path, 'rb') as f:
      data = f.read()
    for match in pattern.finditer(data):
      line = data.count(b'\n', 0, match.start()) + 1
      end = re.search(rb'[\s"\',)]|[^\x20-\x7e]|$', data[match.end():]).start() + match.end()
      found.append(f'{name}:{line}: {data[match.start():end][:120].decode(errors="replace")}')
  return found


def test_no_committed_file_holds_a_path_of_the_machine_it_was_made_on():
  found = _machine_paths(_machine_path(_REPO), _tracked_files())
  assert not found, ('absolute paths in committed files (record them relative to the repository, '
                     'agents/utils/repository.py):\n' + '\n'.join(found))


def test_the_search_finds_a_recorded_machine_path_and_passes_examples(tmp_path):
  checkout = str(tmp_path / 'checkout')
  pattern = _machine_path(checkout)
  home, work = '/' + 'home/someone/', '/' + 'work/'
  records = {
      'record.json': f'{{"policy": "{work}main/agents/pretrained/walk_flat.pt"}}\n',
      'notes.md': f'trained in {home}locogen\n',
      'policy.pt': b'PK\x03\x04\x00init_policy\x00' + f'{checkout}/agents/x.pt'.encode() + b'\x00',
      'ok.md': ('python benchmarks/behaviour_traces.py --out=/tmp/before.npz; '
                'runs/work/policy.pt; https://example.org/home/page; ~/work/locogen\n'),
  }
  for name, content in records.items():
    (tmp_path / name).write_bytes(content if isinstance(content, bytes) else content.encode())
  found = _machine_paths(pattern, [str(tmp_path / name) for name in records])
  assert [line.split(':')[0].rsplit('/', 1)[-1] for line in found] == [
      'record.json', 'notes.md', 'policy.pt'], found
