"""The pretrained controllers, by name: the files in the installed agents/pretrained folder."""

import os

from agents.utils import checkpointing

FOLDER = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'pretrained')


def resolve(name_or_path):
  """The policy file that `name_or_path` means: a file there, else a pretrained controller.

  A pretrained controller is named by its file in the installed agents/pretrained folder, with or
  without '.pt' ('walk_flat', 'walk_flat.pt'), so the name works from any folder. A file at the
  path wins over a name.

  Raises:
    CheckpointError: If it is neither; the message lists the pretrained names.
  """
  path = os.fspath(name_or_path)
  if os.path.isfile(path):
    return path
  folder = FOLDER
  names = sorted(entry[:-len('.pt')] for entry in os.listdir(folder) if entry.endswith('.pt'))
  name = path[:-len('.pt')] if path.endswith('.pt') else path
  if name in names:  # A bare name only: 'runs/walk_flat' is a path that is missing.
    return os.path.join(folder, f'{name}.pt')
  raise checkpointing.CheckpointError(
      f'No checkpoint at {path!r}, and no pretrained controller has that name; the pretrained '
      f'ones are {", ".join(names)}.')
