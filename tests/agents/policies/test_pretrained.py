"""agents/policies/pretrained.py, the committed controllers: the names that evaluate.py's --policy
resolves, the files' hashes, and how the controllers drive.

The episodes and metrics of evaluate.py are tested in tests/agents/test_episode.py.
"""

import math
import os
import shutil
import warnings

import pytest
import torch

import agents
from agents import policies
from agents.utils import checkpointing
import locogen_suite
from tests import helpers

_REPO = helpers.REPO


def test_pretrained_controllers_resolve_by_name_from_any_folder(tmp_path, monkeypatch):
  import agents  # pylint: disable=g-import-not-at-top
  from agents.utils import checkpointing  # pylint: disable=g-import-not-at-top
  from agents import policies  # pylint: disable=g-import-not-at-top
  monkeypatch.chdir(tmp_path)  # No agents/pretrained here.
  shipped = os.path.join(os.path.dirname(agents.__file__), 'pretrained', 'walk_flat.pt')
  assert policies.resolve('walk_flat') == policies.resolve('walk_flat.pt') == shipped
  assert agents.load_policy('walk_pos_x').metadata['task'] == 'walk_pos_x'
  # A file at the path wins over the name.
  shutil.copy(os.path.join(os.path.dirname(shipped), 'walk_neg_y.pt'), tmp_path / 'walk_flat.pt')
  assert policies.resolve('walk_flat.pt') == 'walk_flat.pt'
  assert agents.load_policy('walk_flat.pt').metadata['task'] == 'walk_neg_y'
  # Neither a file nor a name: one error, naming the pretrained controllers.
  for missing in ('walk_flt', 'runs/walk_flat', str(tmp_path / 'walk_pos_x.pt')):
    with pytest.raises(checkpointing.CheckpointError, match='No checkpoint at .*walk_flat, '):
      policies.resolve(missing)


@pytest.mark.parametrize('folder', ['pretrained', os.path.join('pretrained', 'before_takeover')])
def test_pretrained_files_carry_hashes_and_their_references_match(folder):
  folder = os.path.join(_REPO, 'agents', folder)
  names = sorted(n for n in os.listdir(folder) if n.endswith('.pt'))
  assert len(names) >= 6
  referencing = 0
  with warnings.catch_warnings():
    warnings.simplefilter('error')  # No "no content SHA-256" warning.
    for name in names:
      path = os.path.join(folder, name)
      assert checkpointing.HASH_KEY in torch.load(path, weights_only=True), name
      policies.load_policy(path)
      state = checkpointing.load(path)
      for reference in state.get('primitives', ()):
        assert reference['sha256'] == policies.sha256(os.path.join(folder, reference['path']))
      referencing += 'primitives' in state
  assert referencing >= 1  # A steer or selector file, whose primitives lie beside it.


_PRETRAINED = helpers.PRETRAINED


@pytest.mark.parametrize('name', ['goto_steer', 'goto_selector', 'goto_flat', 'walk_flat',
                                  'goto_block_alternate', 'goto_distilled',
                                  'goto_block_alternate_to'])
def test_pretrained_controller_turns_towards_a_moved_goal(name):
  """What dragging the goal in the viewer does, without a screen: move the mocap goal in code."""
  policy = agents.load_policy(os.path.join(_PRETRAINED, f'{name}.pt'))
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'goal': (6.0, 0.0), 'random': 3})
  timestep = env.reset()
  for _ in range(40):  # 2 s towards +x.
    timestep = env.step(policy(timestep))
  physics = env.physics
  start = physics.torso_position()[:2].copy()
  new_goal = start + [0.0, 6.0]  # Now the goal is to the ant's left, in world +y.
  physics.set_goal_position(new_goal)
  timestep = timestep._replace(observation=env.task.get_observation(physics))
  for _ in range(80):  # 4 s.
    timestep = env.step(policy(timestep))
    assert not timestep.last()
  moved = physics.torso_position()[:2] - start
  assert physics.goal_distance() < 6.0 - 2.0, moved  # It closed at least 2 m of the 6.
  angle = math.degrees(math.atan2(moved[1], moved[0]))
  assert 45 < angle < 135, angle  # And it went mostly along +y, not on along +x.
