"""agents/utils/video.py, headless video: the Recorder, and evaluate.py's --video, --camera and
--size."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from agents import episode
from agents.utils import video
import locogen_suite
# Skips where there is no EGL, and fails instead with LOCOGEN_REQUIRE_EGL=1 (as CI sets).
from tests.helpers import egl  # pylint: disable=unused-import

imageio = pytest.importorskip('imageio.v2')


def _frames(path):
  with imageio.get_reader(path) as reader:
    return [np.asarray(frame) for frame in reader]


def _physics():
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0, 'goal': (3, 2)})
  env.reset()
  return env.physics


class _FakeWriter:
  """Stands in for imageio's writer, counting what reaches it and when."""

  def __init__(self):
    self.appended, self.closed = [], False

  def append_data(self, frame):
    self.appended.append(frame.shape)

  def __enter__(self):
    return self

  def __exit__(self, *unused):
    self.closed = True


def test_frames_reach_the_writer_as_they_are_rendered(egl, tmp_path, monkeypatch):
  del egl
  writer = _FakeWriter()
  monkeypatch.setattr(imageio, 'get_writer', lambda path, **kwargs: writer)
  physics = _physics()
  with video.Recorder(str(tmp_path / 'a.mp4'), fps=20, camera='top', height=48, width=64,
                      every=2) as recorder:
    for calls in range(1, 6):
      recorder.add(physics)
      # Every other call renders, and that frame is written at once, not kept.
      assert len(writer.appended) == (calls + 1) // 2
  assert writer.appended == [(48, 64, 3)] * 3 and recorder.frames_written == 3 and writer.closed
  assert not hasattr(recorder, 'save')


@pytest.mark.parametrize('name', ['clip.mp4', 'clip.gif'])
def test_a_recording_appears_whole_at_its_path_on_closing(egl, tmp_path, name):
  del egl
  path = str(tmp_path / name)
  env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 0})
  env.reset()
  recorder = video.Recorder(path, fps=20, camera='tracking', height=64, width=96)
  for _ in range(4):
    recorder.add(env.physics)
    env.step(np.ones(8))  # Moving: GIF writers merge repeated frames.
  assert not os.path.exists(path)  # Until it is finished.
  recorder.close()
  frames = _frames(path)
  assert len(frames) == 4 and frames[0].shape[:2] == (64, 96)
  if name.endswith('.gif'):
    assert imageio.get_reader(path).get_meta_data()['duration'] == 50  # ms: 20 frames/s.
  assert os.listdir(tmp_path) == [name]  # No temporary file left.


def test_a_failed_recording_leaves_no_file(egl, tmp_path):
  del egl
  path = tmp_path / 'clip.mp4'
  with pytest.raises(RuntimeError, match='episode failed'):
    with video.Recorder(str(path), fps=20, camera='top', height=48, width=64) as recorder:
      recorder.add(_physics())
      raise RuntimeError('episode failed')
  assert not os.listdir(tmp_path)


def test_an_unknown_camera_names_the_models_cameras(egl, tmp_path):
  del egl
  with pytest.raises(ValueError, match=r"'side'.*'tracking', 'overhead', 'top'"):
    with video.Recorder(str(tmp_path / 'clip.mp4'), fps=20, camera='tracking+side') as recorder:
      recorder.add(_physics())
  assert not os.listdir(tmp_path)


def test_the_inset_shows_the_second_camera_in_the_top_right_corner(egl, tmp_path, monkeypatch):
  del egl
  frames = []
  writer = _FakeWriter()
  writer.append_data = frames.append
  monkeypatch.setattr(imageio, 'get_writer', lambda path, **kwargs: writer)
  physics = _physics()
  with video.Recorder(str(tmp_path / 'a.mp4'), fps=20, camera='tracking+top', height=240,
                      width=320) as recorder:
    recorder.add(physics)
  [frame] = frames
  side = 240 * 2 // 5 // 2 * 2
  inset = frame[10:10 + side, 320 - 10 - side:320 - 10]
  np.testing.assert_array_equal(inset, physics.render(side, side, camera_id='top'))
  assert (frame[8, 320 - side - 12:320 - 8] == 230).all()  # Its light frame.
  # The rest is the tracking camera's view.
  np.testing.assert_array_equal(frame[120:], physics.render(240, 320, camera_id='tracking')[120:])


def test_frames_larger_than_the_models_buffer_are_recorded(egl, tmp_path):
  # The model's offscreen buffer is 640x480; the recorder enlarges it before the first frame.
  del egl
  env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 0})
  env.reset()
  path = str(tmp_path / 'wide.mp4')
  with video.Recorder(path, fps=20, camera='tracking', height=720, width=1280) as recorder:
    recorder.add(env.physics)
  assert _frames(path)[0].shape == (720, 1280, 3)


def test_evaluate_records_the_tracking_camera_at_640x480_by_default(egl, tmp_path):
  del egl
  path = str(tmp_path / 'walk.mp4')
  episode.evaluate(lambda time_step: np.zeros(8), 'walk_pos_x', {'time_limit': 0.25},
                   episodes=2, video=path)
  frames = _frames(path)
  assert len(frames) == 2 * 6  # Each episode: its first observation and 5 steps.
  assert frames[0].shape == (480, 640, 3)


def test_evaluate_cli_records_with_camera_and_size_and_prints_the_table(egl, tmp_path):
  del egl
  out, metrics = tmp_path / 'goto.mp4', tmp_path / 'metrics.json'
  result = subprocess.run(
      [sys.executable, '-m', 'agents.evaluate', '--policy=walk_flat', '--task=goto',
       '--episodes=1', '--task_kwargs={"time_limit": 0.5}', f'--video={out}', '--camera=top',
       '--size=320x240', f'--json={metrics}'],
      cwd=tmp_path, capture_output=True, text=True, timeout=240, check=False)
  assert result.returncode == 0, result.stderr[-2000:]
  assert 'evaluation of walk_flat on goto' in result.stdout
  assert 'success_rate' in result.stdout and f'video: {out}' in result.stdout
  assert json.loads(metrics.read_text())['episodes'] == 1
  frames = _frames(str(out))
  assert len(frames) == 11 and frames[0].shape == (240, 320, 3)
  bad = subprocess.run([sys.executable, '-m', 'agents.evaluate', '--policy=walk_flat',
                        '--size=640'], cwd=tmp_path, capture_output=True, text=True, timeout=240,
                       check=False)
  assert bad.returncode != 0 and 'WIDTHxHEIGHT' in bad.stderr and 'Traceback' not in bad.stderr


def test_video_and_atomic_text(tmp_path):
  pytest.importorskip('imageio')
  from agents import episode  # pylint: disable=g-import-not-at-top
  from agents.utils import files  # pylint: disable=g-import-not-at-top
  if os.environ.get('MUJOCO_GL') == 'disable':
    pytest.skip('rendering is off (no libEGL)')
  path = str(tmp_path / 'episode.gif')
  episode.evaluate(lambda ts: np.zeros(8), 'goto', {'time_limit': 0.5}, episodes=1, video=path)
  assert os.path.getsize(path) > 1000
  files.write_text(str(tmp_path / 'a.json'), '{}')
  assert open(tmp_path / 'a.json').read() == '{}'
  assert oct(os.stat(tmp_path / 'a.json').st_mode & 0o777) != oct(0o600)
  assert not [f for f in os.listdir(tmp_path) if f.startswith('.tmp')]
