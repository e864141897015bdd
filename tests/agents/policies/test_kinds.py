"""agents/policies/kinds.py: every kind of policy file is registered where it is defined, so that
loading a file, or failing to, imports no learning method (issue 33)."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from agents import networks
from agents import policies
from agents.learners import sac
from agents.policies import kinds
from tests import helpers

# Loads one file in a fresh interpreter and prints its error, if any, and the method modules
# that loading it imported.
_LOAD = textwrap.dedent('''
    import json, sys
    from agents import policies
    from agents.utils import checkpointing
    try:
      policies.load_policy(sys.argv[1])
      error = None
    except checkpointing.CheckpointError as e:
      error = str(e)
    print(json.dumps({'error': error, 'methods': sorted(
        name for name in sys.modules if name.split('.')[:2] == ['agents', 'methods'])}))
''')


def _load_in_a_fresh_process(path, **environment):
  env = {k: v for k, v in os.environ.items()
         if k not in ('LOCOGEN_METHODS', kinds.EXTRA_KINDS_VARIABLE)}
  result = subprocess.run([sys.executable, '-c', _LOAD, path], capture_output=True, text=True,
                          cwd=helpers.REPO, env=dict(env, **environment), timeout=120)
  assert result.returncode == 0, result.stderr
  return json.loads(result.stdout.splitlines()[-1])


@pytest.mark.parametrize('name', ['goto_flat.pt', 'walk_pos_x.pt', 'goto_selector.pt',
                                  'goto_steer.pt', 'before_takeover/goto_selector.pt',
                                  'before_takeover/goto_steer.pt'])
def test_a_committed_file_loads_without_importing_a_method(name):
  loaded = _load_in_a_fresh_process(os.path.join(helpers.PRETRAINED, name))
  assert loaded == {'error': None, 'methods': []}


def test_a_sac_file_loads_without_importing_a_method(tmp_path):
  # No SAC file is committed: this one is written as --agent=sac writes its policy.
  config = networks.NetworkConfig(('joint_angles',), 8, 8, hidden=(16, 16), activation='relu')
  path = str(tmp_path / 'policy.pt')
  policies.squashed_gaussian.save(path, sac.SquashedGaussianPolicy(config), {'task': 'walk'})
  assert _load_in_a_fresh_process(path) == {'error': None, 'methods': []}


def test_an_unknown_kind_lists_the_known_kinds_without_importing_a_method(tmp_path):
  path = str(tmp_path / 'policy.pt')
  policies.save(path, 'no_such_kind', metadata={})
  loaded = _load_in_a_fresh_process(path)
  assert "kind 'no_such_kind'" in loaded['error']
  for kind in ('gaussian', 'selector', 'steer', 'squashed_gaussian'):
    assert repr(kind) in loaded['error']
  assert loaded['methods'] == []


def test_a_kind_kept_outside_is_imported_by_name(tmp_path):
  (tmp_path / 'toy_kind.py').write_text(textwrap.dedent('''
      from agents.policies import kinds
      kinds.register('toy', lambda path, state: state['metadata'])
  '''))
  path = str(tmp_path / 'policy.pt')
  policies.save(path, 'toy', metadata={})
  assert "kind 'toy'" in _load_in_a_fresh_process(path)['error']
  loaded = _load_in_a_fresh_process(path, PYTHONPATH=str(tmp_path),
                                    **{kinds.EXTRA_KINDS_VARIABLE: 'toy_kind'})
  assert loaded == {'error': None, 'methods': []}


def test_a_kind_is_registered_once():
  assert kinds.loader('steer') is policies.steer.load
  assert kinds.register('steer', policies.steer.load) is policies.steer.load  # Again: the same.
  with pytest.raises(ValueError, match="'steer' is registered twice"):
    kinds.register('steer', policies.selector.load)
