"""The built wheel and sdist install a working locogen_suite that does not lean on the repository.

Each distribution is built from a copy of the working tree (so the checkout gains no build/ or
egg-info), installed with --no-deps into a fresh venv that sees this interpreter's dependencies
through a .pth file, and exercised from a directory outside the repository. Nothing here needs the
network: builds use --no-build-isolation and installs use --no-index.
"""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import zipfile

import pytest

pytestmark = pytest.mark.slow

_REPO = Path(__file__).resolve().parents[1]
_MODEL = 'locogen_suite/models/locogen_ant.xml'
_TASKS = {'walk', 'walk_pos_x', 'walk_neg_x', 'walk_pos_y', 'walk_neg_y', 'goto', 'joystick',
          'walk_rough', 'goto_rough', 'goto_obstacles'}
_TIMEOUT = 180

# Run by the fresh venv's interpreter: loads and steps every task, reports where things came from.
_CHECK = r'''
import importlib.metadata, importlib.resources, json, sys, xml
import numpy as np
from dm_control import suite
import locogen_suite

tasks = []
for domain_name, task_name in locogen_suite.ALL_TASKS:
  env = locogen_suite.load(domain_name, task_name, task_kwargs={'random': 0})
  env.reset()
  for _ in range(3):
    time_step = env.step(np.zeros(env.action_spec().shape))
  assert 0.0 <= time_step.reward <= 1.0, (task_name, time_step.reward)
  tasks.append([domain_name, task_name])
env = suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
env.reset()
env.step(np.zeros(env.action_spec().shape))

distribution = importlib.metadata.distribution('locogen')

# Pretrained controllers by name, from a folder that holds none of them.
import agents
from agents import policies
from agents.utils import checkpointing
policy = agents.load_policy('walk_flat')
action = policy(env.reset())
try:
  agents.load_policy('no_such_controller')
  unknown = None
except checkpointing.CheckpointError as error:
  unknown = str(error)
print(json.dumps({
    'package': locogen_suite.__file__,
    'model': str(importlib.resources.files('locogen_suite.models').joinpath('locogen_ant.xml')),
    'model_physics': type(env.physics).__module__,
    'distribution': str(distribution.locate_file('')),
    'pretrained': [policies.resolve('walk_flat'), policies.resolve('walk_flat.pt')],
    'action': [float(a) for a in action],
    'unknown_name': unknown,
    'xml': xml.__file__,
    'tasks': tasks,
}))
'''


def _run(args, cwd=None, env=None):
  result = subprocess.run([str(arg) for arg in args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=_TIMEOUT, check=False)
  assert result.returncode == 0, (
      f'{" ".join(map(str, args))} failed:\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}')
  return result.stdout


def _source_files():
  """Paths of the working tree that a commit would hold: tracked and unignored untracked files."""
  git = shutil.which('git')
  if git and (_REPO / '.git').exists():
    listing = _run([git, '-C', _REPO, 'ls-files', '-z', '--cached', '--others',
                    '--exclude-standard'])
    return sorted({path for path in listing.split('\0') if path})
  ignored = {'.git', 'build', 'dist', '.pytest_cache', '__pycache__', 'venv', '.venv', 'runs'}
  return sorted(str(path.relative_to(_REPO)) for path in _REPO.rglob('*')
                if not ignored & set(path.relative_to(_REPO).parts)
                and not path.name.endswith('.egg-info') and (path.is_file() or path.is_symlink()))


@pytest.fixture(scope='module')
def source_tree(tmp_path_factory):
  """A copy of the working tree, symlinks kept as symlinks."""
  root = tmp_path_factory.mktemp('source') / 'locogen'
  for relative in _source_files():
    source, target = _REPO / relative, root / relative
    if not (source.exists() or source.is_symlink()):
      continue  # Deleted in the working tree but not yet in the index.
    target.parent.mkdir(parents=True, exist_ok=True)
    if source.is_symlink():
      target.symlink_to(os.readlink(source))
    elif source.is_file():
      shutil.copy2(source, target)
  assert (root / 'setup.py').is_file()
  assert (root / _MODEL).is_file(), 'the models symlink did not survive the copy'
  return root


@pytest.fixture(scope='module')
def distributions(source_tree, tmp_path_factory):
  """Builds {'wheel': path, 'sdist': path} from the copied tree."""
  out = tmp_path_factory.mktemp('dist')
  _run([sys.executable, '-m', 'pip', 'wheel', '--no-deps', '--no-build-isolation', '--no-index',
        '--disable-pip-version-check', '--wheel-dir', out, source_tree])
  # setuptools' PEP 517 hook, as `python -m build --sdist --no-isolation` would call it.
  _run([sys.executable, '-c',
        'import sys; from setuptools import build_meta; build_meta.build_sdist(sys.argv[1])', out],
       cwd=source_tree)
  wheels, sdists = list(out.glob('locogen-*.whl')), list(out.glob('locogen-*.tar.gz'))
  assert len(wheels) == 1 and len(sdists) == 1, list(out.iterdir())
  return {'wheel': wheels[0], 'sdist': sdists[0]}


def _clean_environment():
  env = {key: value for key, value in os.environ.items()
         if key not in ('PYTHONPATH', 'PYTHONHOME', 'PYTHONSTARTUP', 'PYTHONUSERBASE', 'PIP_USER')}
  env['PIP_DISABLE_PIP_VERSION_CHECK'] = '1'
  env['PYTHONNOUSERSITE'] = '1'
  return env


def _fresh_venv(root):
  """Creates a venv without packages that sees this interpreter's site-packages; returns paths."""
  _run([sys.executable, '-m', 'venv', '--without-pip', root])
  python = root / ('Scripts/python.exe' if os.name == 'nt' else 'bin/python')
  paths = json.loads(_run([python, '-c', 'import json, sysconfig; '
                           'print(json.dumps(sysconfig.get_paths()))'], env=_clean_environment()))
  purelib = Path(paths['purelib'])
  purelib.mkdir(parents=True, exist_ok=True)
  ours = sysconfig.get_paths()
  # Plain path lines: the dependencies' own .pth files (such as an editable locogen's finder) are
  # not run, so the only locogen_suite this venv can import is the one installed into it.
  lines = dict.fromkeys([ours['purelib'], ours['platlib']])
  (purelib / '_locogen_test_dependencies.pth').write_text('\n'.join(lines) + '\n')
  return python, purelib


@pytest.fixture(scope='module', params=['wheel', 'sdist'])
def installed(request, distributions, tmp_path_factory):
  """Installs one distribution into a fresh venv and runs the check from outside the repo."""
  kind = request.param
  python, purelib = _fresh_venv(tmp_path_factory.mktemp(f'venv_{kind}'))
  env = _clean_environment()
  # --ignore-installed: pip must not touch the locogen it can see in the dependencies' venv.
  _run([python, '-m', 'pip', 'install', '--no-deps', '--no-index', '--no-build-isolation',
        '--ignore-installed', '--no-compile', '--no-warn-script-location',
        distributions[kind]], env=env)
  elsewhere = tmp_path_factory.mktemp(f'elsewhere_{kind}')
  report = json.loads(_run([python, '-c', _CHECK], cwd=elsewhere, env=env).splitlines()[-1])
  # README's quickstart, less the video (the rendering tests cover that), from outside the repo.
  report['quickstart'] = _run([python, '-m', 'agents.evaluate', '--policy=goto_command',
                               '--task=goto', '--episodes=1', '--task_kwargs={"time_limit": 1}'],
                              cwd=elsewhere, env=env)
  return kind, purelib.resolve(), report


def _is_within(path, directory):
  return Path(path).resolve().is_relative_to(Path(directory).resolve())


def test_installed_package_loads_and_steps_every_task(installed):
  _, _, report = installed
  assert {task for _, task in report['tasks']} == _TASKS
  assert report['model_physics'] == 'locogen_suite.ant_model'


def test_installed_package_and_model_come_from_the_install_not_the_repo(installed):
  _, purelib, report = installed
  for key in ('package', 'model', 'distribution'):
    assert _is_within(report[key], purelib), (key, report[key])
    assert not _is_within(report[key], _REPO), (key, report[key])
  model = Path(report['model'])
  assert model.is_file() and not model.is_symlink()
  assert model.read_bytes() == (_REPO / 'xml' / 'locogen_ant.xml').read_bytes()


def test_installed_package_does_not_shadow_the_standard_library_xml(installed):
  _, purelib, report = installed
  assert not _is_within(report['xml'], purelib)
  assert _is_within(report['xml'], sysconfig.get_paths()['stdlib'])
  assert not (purelib / 'xml').exists()


# setup.py declares no entry points (Gymnasium 1.0 dropped plugin loading; see its comment), so
# there is none to load. What the install must resolve by name are the pretrained controllers.
def test_installed_package_loads_pretrained_controllers_by_name_from_any_folder(installed):
  _, purelib, report = installed
  shipped = (_REPO / 'agents' / 'pretrained' / 'walk_flat.pt').read_bytes()
  for path in report['pretrained']:
    assert _is_within(path, purelib) and not _is_within(path, _REPO), path
    assert Path(path).read_bytes() == shipped
  assert len(report['action']) == 8 and all(abs(a) <= 1 for a in report['action'])
  assert 'walk_flat' in report['unknown_name'] and 'walk_pos_x' in report['unknown_name']
  assert 'evaluation of goto_command on goto' in report['quickstart']
  assert 'success_rate' in report['quickstart']


def test_wheel_holds_the_model_and_no_xml_package(distributions):
  with zipfile.ZipFile(distributions['wheel']) as wheel:
    names = wheel.namelist()
    assert _MODEL in names
    assert wheel.read(_MODEL) == (_REPO / 'xml' / 'locogen_ant.xml').read_bytes()
    assert 'locogen_suite/__init__.py' in names and 'locogen_suite/locogen_ant.py' in names
    assert 'xml/__init__.py' not in names
    assert not [name for name in names if name.split('/')[0] == 'xml']
    top_level = [name for name in names if name.endswith('.dist-info/top_level.txt')]
    if top_level:
      assert 'xml' not in wheel.read(top_level[0]).decode().split()


def test_sdist_holds_the_model_and_what_setup_py_reads(distributions):
  with tarfile.open(distributions['sdist']) as sdist:
    members = {member.name.split('/', 1)[1]: member for member in sdist.getmembers()
               if '/' in member.name}
  for name in ('setup.py', 'README.md', 'locogen_suite/__init__.py', _MODEL):
    assert name in members, name
  assert members[_MODEL].isfile()
