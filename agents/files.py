"""Atomic file writes: a reader, or a run killed mid-write, sees the old file or the new one."""

import contextlib
import os
import tempfile


@contextlib.contextmanager
def atomic_path(path):
  """Yields a temporary path next to `path`; on success it is flushed and renamed over `path`."""
  folder = os.path.dirname(os.path.abspath(path))
  os.makedirs(folder, exist_ok=True)
  handle, temporary = tempfile.mkstemp(dir=folder, prefix='.tmp-',
                                       suffix=os.path.splitext(path)[1])
  os.close(handle)
  try:
    yield temporary
    with open(temporary, 'rb+') as f:
      os.fsync(f.fileno())
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(temporary, 0o666 & ~mask)  # mkstemp makes files private; give the usual rights.
    os.replace(temporary, path)
  finally:
    if os.path.exists(temporary):
      os.remove(temporary)


def write_text(path, text):
  """Writes `text` to `path` atomically."""
  with atomic_path(path) as temporary:
    with open(temporary, 'w') as f:
      f.write(text)
