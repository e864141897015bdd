"""Headless video of episodes, streamed to the encoder frame by frame."""

import contextlib

from agents.utils import files


def _camera_id(physics, camera):
  """`camera` (a name, an id, or an id as text) checked against the model's cameras."""
  names = [physics.model.id2name(i, 'camera') for i in range(physics.model.ncam)]
  if isinstance(camera, str) and camera.lstrip('-').isdigit():
    camera = int(camera)
  if camera in names or (isinstance(camera, int) and -1 <= camera < len(names)):
    return camera
  raise ValueError(f'Unknown camera {camera!r}; this model has {names} (ids 0-{len(names) - 1}, '
                   'or -1 for the free camera).')


class Recorder:
  """Renders every `every`-th `add(physics)` and hands the frame to imageio's writer at once.

  Frames are not kept, so a long recording costs no memory, and ffmpeg encodes in its own process
  while the next frames render. `camera` is a camera name or id; 'A+B' shows camera B as an inset
  in the top right corner of camera A's view (say 'tracking+top': the gait, and where the goal
  is). `render_flags` are dm_control's `render_flag_overrides`, such as {'shadow': False}.

  The file (.mp4, or .gif) appears at `path` whole when the recorder closes (`close()`, or the end
  of a `with` block), and not at all if recording fails. Needs imageio (the 'video' extra).
  """

  def __init__(self, path, fps, camera=0, height=480, width=640, every=1, render_flags=None):
    try:
      import imageio.v2 as imageio  # pylint: disable=g-import-not-at-top
    except ImportError as e:
      raise ImportError('Writing videos needs imageio: pip install "locogen[video]".') from e
    self._cameras = camera.split('+') if isinstance(camera, str) else [camera]
    if len(self._cameras) > 2:
      raise ValueError(f'camera {camera!r}: one camera, or two as MAIN+INSET.')
    if len(self._cameras) == 2 and height * 2 // 5 + 12 > width:
      raise ValueError(f'A {width}x{height} frame is too narrow for an inset of camera '
                       f'{self._cameras[1]!r}.')
    self._height, self._width, self._every = height, width, every
    self._render_flags = render_flags
    self._checked = False
    self._calls = 0
    self.frames_written = 0
    # GIFs are timed per frame in milliseconds; video formats take frames per second.
    timing = ({'duration': 1000 / fps, 'loop': 0} if path.lower().endswith('.gif') else
              {'fps': fps})
    # On closing, the writer finishes first, then the temporary file is renamed over `path`; if
    # opening fails, the `with` removes the temporary file.
    with contextlib.ExitStack() as stack:
      temporary = stack.enter_context(files.atomic_path(path))
      self._writer = stack.enter_context(imageio.get_writer(temporary, **timing))
      self._stack = stack.pop_all()

  def add(self, physics):
    self._calls += 1
    if (self._calls - 1) % self._every:
      return
    if not self._checked:
      self._cameras = [_camera_id(physics, camera) for camera in self._cameras]
      # The model's offscreen buffer (640x480) bounds a frame. It is allocated with the first
      # rendering context, so a larger frame enlarges it first (once rendered, too late).
      buffer = physics.model.vis.global_
      buffer.offwidth = max(buffer.offwidth, self._width)
      buffer.offheight = max(buffer.offheight, self._height)
      self._checked = True
    frame = self._render(physics, self._cameras[0], self._height, self._width)
    if len(self._cameras) == 2:
      # A square inset, 2/5 of the height, inside a 2-pixel light frame.
      side = self._height * 2 // 5 // 2 * 2
      inset = self._render(physics, self._cameras[1], side, side)
      top, right = 8, self._width - 8
      frame[top:top + side + 4, right - side - 4:right] = 230
      frame[top + 2:top + side + 2, right - side - 2:right - 2] = inset
    self._writer.append_data(frame)
    self.frames_written += 1

  def _render(self, physics, camera, height, width):
    flags = {'render_flag_overrides': self._render_flags} if self._render_flags else {}
    return physics.render(height, width, camera_id=camera, **flags)

  def close(self):
    """Finishes the file and puts it at its path."""
    self._stack.close()

  def __enter__(self):
    return self

  def __exit__(self, *exc_info):
    # On an exception, the atomic path removes the unfinished file.
    return self._stack.__exit__(*exc_info)
