"""Atomic file writes: a reader, or a run killed mid-write, sees the old file or the new one."""

import contextlib
import errno
import os
import secrets

_PREFIX = '.tmp-'  # Temporary files are .tmp-PID-RANDOM.EXT beside their target.
# A full disk, or a used-up quota: the errors a write may get that freeing space cures.
NO_SPACE = (errno.ENOSPC, errno.EDQUOT)


def free_bytes(folder):
  """The bytes an unprivileged writer may still use on `folder`'s file system (None if unknown)."""
  try:
    stat = os.statvfs(folder)
  except OSError:
    return None
  return stat.f_bavail * stat.f_frsize


class NoSpaceError(OSError):
  """A write found no space left (ENOSPC, or EDQUOT): the file is as it was before the write.

  Its message is one line: the file, the bytes it needed and the space left, which is measured
  once the write's temporary file is gone.
  """

  def __init__(self, path, needed, cause):
    super().__init__(cause.errno, cause.strerror, path)
    self.needed = needed
    self.free = free_bytes(os.path.dirname(os.path.abspath(path)))

  def __str__(self):
    free = 'an unknown number' if self.free is None else f'{self.free:,}'
    return (f'{self.strerror}: writing {self.filename} needs {self.needed:,} bytes, and '
            f'{free} are left there.')


def _fsync_folder(folder):
  # The rename is only durable once the folder's entry is on disk too.
  descriptor = os.open(folder, os.O_RDONLY | getattr(os, 'O_DIRECTORY', 0))
  try:
    os.fsync(descriptor)
  except OSError:  # Some file systems cannot sync folders; the rename is still atomic.
    pass
  finally:
    os.close(descriptor)


@contextlib.contextmanager
def atomic_path(path):
  """Yields a temporary path next to `path`; on success it is flushed and renamed over `path`."""
  folder = os.path.dirname(os.path.abspath(path))
  os.makedirs(folder, exist_ok=True)
  temporary = os.path.join(
      folder, f'{_PREFIX}{os.getpid()}-{secrets.token_hex(6)}{os.path.splitext(path)[1]}')
  # Created with mode 0o666, which the kernel reduces by the umask: the usual rights, with no
  # os.umask() call (that sets the mask for every thread while it reads it).
  os.close(os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
  try:
    yield temporary
    with open(temporary, 'rb+') as f:
      os.fsync(f.fileno())
    os.replace(temporary, path)
    _fsync_folder(folder)
  finally:
    if os.path.exists(temporary):
      os.remove(temporary)


@contextlib.contextmanager
def _reporting_no_space(path, needed):
  # Outside atomic_path, so the temporary file is gone when the space left is measured.
  try:
    yield
  except OSError as e:
    if e.errno not in NO_SPACE or isinstance(e, NoSpaceError):
      raise
    raise NoSpaceError(path, needed, e) from None


def write_bytes(path, data):
  """Writes `data` to `path` atomically.

  A full disk raises NoSpaceError and leaves `path` as it was.
  """
  with _reporting_no_space(path, len(data)):
    with atomic_path(path) as temporary:
      with open(temporary, 'wb') as f:
        f.write(data)


def write_text(path, text):
  """Writes `text` to `path` atomically.

  A full disk raises NoSpaceError and leaves `path` as it was.
  """
  with _reporting_no_space(path, len(text.encode())):
    with atomic_path(path) as temporary:
      with open(temporary, 'w') as f:
        f.write(text)


def _alive(pid):
  try:
    os.kill(pid, 0)
  except ProcessLookupError:
    return False
  except PermissionError:  # Someone else's process.
    return True
  return True


def remove_stale_temporaries(folder):
  """Removes the temporary files in `folder` left by writers that died (a kill -9 mid-write).

  Returns their names. A file of a writer that is still running (its PID is in the name) stays.
  """
  removed = []
  for name in sorted(os.listdir(folder)):
    if not name.startswith(_PREFIX):
      continue
    pid = name[len(_PREFIX):].split('-')[0]
    if pid.isdigit() and _alive(int(pid)):
      continue
    try:
      os.remove(os.path.join(folder, name))
      removed.append(name)
    except (FileNotFoundError, IsADirectoryError, PermissionError):
      pass
  return removed
