"""Headless video recording of episodes."""

from agents import files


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
    # GIFs are timed per frame in milliseconds; video formats take frames per second.
    timing = ({'duration': 1000 / fps, 'loop': 0} if path.lower().endswith('.gif') else
              {'fps': fps})
    with files.atomic_path(path) as temporary:
      imageio.mimwrite(temporary, self.frames, **timing)
