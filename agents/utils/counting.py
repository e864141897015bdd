"""A counter of steps, episodes and updates, injected into loops and learners as in Acme."""

import threading


class Counter:
  """Keeps running totals; a child counter also adds into its parent, under a prefix."""

  def __init__(self, parent=None, prefix='', initial=None):
    self._parent = parent
    self._prefix = prefix
    self._counts = dict(initial or {})
    self._lock = threading.Lock()

  def increment(self, **counts):
    """Adds `counts` to the totals and returns all totals."""
    with self._lock:
      for key, value in counts.items():
        self._counts[key] = self._counts.get(key, 0) + value
    if self._parent is not None:
      self._parent.increment(**{f'{self._prefix}{k}': v for k, v in counts.items()})
    return self.get_counts()

  def get_counts(self):
    with self._lock:
      return dict(self._counts)

  def save(self):
    return self.get_counts()

  def restore(self, counts):
    with self._lock:
      self._counts = dict(counts)
