"""What evaluate.py resolves --policy to; its episodes and metrics are tested in test_episode.py."""

import os
import shutil

import pytest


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
