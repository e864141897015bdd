"""Headless video recording of episodes, and atomic writes of small files."""

import os
import tempfile


def write_text_atomic(path, text):
  """Writes `text` to `path` through a temporary file and a rename."""
  folder = os.path.dirname(os.path.abspath(path))
  os.makedirs(folder, exist_ok=True)
  handle, temporary = tempfile.mkstemp(dir=folder, prefix='.tmp-')
  with os.fdopen(handle, 'w') as f:
    f.write(text)
  os.replace(temporary, path)


class Recorder:
  """Collects frames from a camera; `save` writes them with imageio (the 'video' extra)."""

  def __init__(self, camera=0, height=240, width=320):
    self._camera, self._height, self._width = camera, height, width
    self.frames = []

  def add(self, physics):
    self.frames.append(physics.render(self._height, self._width, camera_id=self._camera))

  def save(self, path, fps):
    try:
      import imageio.v2 as imageio  # pylint: disable=g-import-not-at-top
    except ImportError as e:
      raise ImportError('Writing videos needs imageio: pip install "locogen[video]".') from e
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    suffix = os.path.splitext(path)[1]
    handle, temporary = tempfile.mkstemp(dir=folder, prefix='.tmp-', suffix=suffix)
    os.close(handle)
    try:
      imageio.mimwrite(temporary, self.frames, fps=fps)
      os.replace(temporary, path)
    finally:
      if os.path.exists(temporary):
        os.remove(temporary)
