"""benchmarks/import_graph.py: the rooms, arrows and circles it reads off a tiny fake package."""

import textwrap

import pytest

from tests import helpers

import_graph = helpers.load_script('benchmarks/import_graph.py')

# core -> envs.wrap -> utils.files -> (import_module) core closes one circle across three rooms.
_FILES = {
    'agents/__init__.py': '',
    'agents/core.py': 'from agents.envs import wrap\n',
    'agents/run.py': 'import os\nfrom agents import envs\nfrom agents import core as core_lib\n',
    'agents/envs/__init__.py': '',
    'agents/envs/wrap.py': 'from ..utils import files\nimport locogen_suite.task\n',
    'agents/utils/__init__.py': '',
    'agents/utils/files.py': '''
        import importlib

        def later():
          return importlib.import_module('agents.core')
        ''',
    'agents/tests/test_core.py': 'from agents import run\n',  # Left out, with its folder.
    'locogen_suite/__init__.py': 'from locogen_suite import task\n',
    'locogen_suite/task.py': 'import numpy\n"""import agents.run is only text."""\n',
}


@pytest.fixture(name='graph')
def _graph(tmp_path):
  for name, text in _FILES.items():
    (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / name).write_text(textwrap.dedent(text))
  return import_graph.build_graph(str(tmp_path))


def test_rooms_and_arrows(graph):
  assert graph['rooms'] == ['agents/__init__', 'agents/core', 'agents/envs', 'agents/run',
                            'agents/utils', 'locogen_suite']
  # The value says dashed: every import behind the arrow is an import_module call.
  assert graph['arrows'] == {
      ('agents/core', 'agents/envs'): False,
      ('agents/envs', 'agents/utils'): False,
      ('agents/envs', 'locogen_suite'): False,
      ('agents/utils', 'agents/core'): True,
      ('agents/run', 'agents/envs'): False,
      ('agents/run', 'agents/core'): False,
  }


def test_circles(graph):
  assert import_graph.circles(graph['modules'], graph['edges']) == [
      ['agents.core', 'agents.envs.wrap', 'agents.utils.files']]
  assert import_graph.circles(graph['rooms'], graph['arrows']) == [
      ['agents/core', 'agents/envs', 'agents/utils']]


def test_layers_put_importers_above_and_one_arrow_of_the_circle_upward(graph):
  floor, upward = import_graph.layers(graph['rooms'], graph['arrows'])
  assert len(upward) == 1 and upward < {('agents/core', 'agents/envs'),
                                        ('agents/envs', 'agents/utils'),
                                        ('agents/utils', 'agents/core')}
  for a, b in graph['arrows']:
    assert (floor[a] < floor[b]) == ((a, b) in upward), (a, b, floor)
  assert floor['agents/run'] == max(floor.values())
