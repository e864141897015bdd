"""An adder that writes batched transitions, optionally n-step, into a replay table.

`ReplayTable` is a ring buffer of transitions in preallocated numpy arrays: observation, action,
reward, discount and next observation, flat float32. Its `discount` is the environment's
bootstrap factor times gamma^(k - 1) for a k-step transition, after Acme's n-step transitions:
the learner multiplies it by gamma once more. A fall is stored with discount 0 (no bootstrap); a
time limit with the environment's discount 1, so the learner bootstraps from `next_observation`.

The table is not checkpointed: at 1M transitions of this Ant it would hold 0.3 GB, against a few
MB for the networks. A resumed run starts with an empty table and, until it holds the learner's
`warmup_steps` transitions, acts with the restored policy (not at random) and makes no updates:
at the default 5000 that costs a few seconds of acting, and the first updates after it sample only
recent experience of the restored policy, until the table has grown again.
"""

import collections

import dm_env
import numpy as np

from agents import core
from agents.envs import observations

Transitions = collections.namedtuple(
    'Transitions', 'observation action reward discount next_observation')


class ReplayTable:
  """The last `capacity` transitions, sampled uniformly."""

  def __init__(self, capacity, observation_size, action_size):
    self.capacity = int(capacity)
    self._arrays = Transitions(
        observation=np.zeros((self.capacity, observation_size), np.float32),
        action=np.zeros((self.capacity, action_size), np.float32),
        reward=np.zeros(self.capacity, np.float32),
        discount=np.zeros(self.capacity, np.float32),
        next_observation=np.zeros((self.capacity, observation_size), np.float32))
    self.num_added = 0  # Transitions ever added, including those overwritten since.

  def __len__(self):
    return min(self.num_added, self.capacity)

  def add(self, transitions):
    """Appends a batch of transitions (a `Transitions` of arrays with a leading batch axis)."""
    count = len(transitions.reward)
    if count > self.capacity:  # Only the newest `capacity` would survive anyway.
      transitions = Transitions(*(x[-self.capacity:] for x in transitions))
      self.num_added += count - self.capacity
      count = self.capacity
    rows = (self.num_added + np.arange(count)) % self.capacity
    for array, values in zip(self._arrays, transitions):
      array[rows] = values
    self.num_added += count

  def newest(self, count):
    """The `count` most recently added transitions (at most those still held), oldest first."""
    count = min(count, len(self))
    rows = (self.num_added - count + np.arange(count)) % self.capacity
    return {name: array[rows] for name, array in zip(Transitions._fields, self._arrays)}

  def sample(self, batch_size, generator):
    """Draws transitions uniformly with replacement, as a dict of arrays.

    `batch_size` may be a shape: (K, B) gives K batches of B in one gather, which costs less than
    K separate draws.
    """
    if not len(self):
      raise ValueError('Cannot sample from an empty replay table.')
    rows = generator.integers(0, len(self), size=batch_size)
    return {name: array[rows] for name, array in zip(Transitions._fields, self._arrays)}


class ReplayAdder(core.Adder):
  """Turns batched timesteps into (n-step) transitions written to a `ReplayTable`.

  For n > 1 the reward is sum_i gamma^i r_i over up to n steps, and an episode's end flushes its
  shorter tails, so every step of an episode starts one transition. The step after a LAST only
  resets that environment (dm_env's convention): it stores nothing.
  """

  def __init__(self, table, obs_keys, n_step=1, discount=0.99):
    if n_step < 1:
      raise ValueError(f'n_step must be at least 1, got {n_step}.')
    self._table = table
    self._keys = tuple(obs_keys)
    self._n, self._gamma = int(n_step), float(discount)
    self._observation = None
    self.reset()

  def reset(self):
    # Each environment's pending steps, oldest first, in the last `_count` of its n slots.
    self._window = None
    self._count = None

  def add_first(self, timestep):
    self._observation = observations.flatten(timestep.observation, self._keys)
    if self._observation.ndim == 1:
      raise ValueError('ReplayAdder expects batched timesteps (see agents/envs/vector_env.py).')
    self._last = np.asarray(timestep.step_type) == dm_env.StepType.LAST
    self.reset()

  def _start(self, action):
    shape = (len(self._observation), self._n)
    self._window = {
        'observation': np.zeros(shape + self._observation.shape[1:], np.float32),
        'action': np.zeros(shape + action.shape[1:], np.float32),
        'reward': np.zeros(shape, np.float32), 'discount': np.ones(shape, np.float32)}
    self._count = np.zeros(shape[0], int)

  def add(self, action, next_timestep, extras=None):
    action = np.asarray(action, np.float32)
    next_observation = observations.flatten(next_timestep.observation, self._keys)
    if self._window is None:
      self._start(action)
    window = self._window
    moved = ~self._last  # False where this step only reset the environment.
    # Shift each moved environment's window by one slot and append this step at the end.
    step = {'observation': self._observation, 'action': action,
            'reward': np.asarray(next_timestep.reward, np.float32),
            'discount': np.asarray(next_timestep.discount, np.float32)}
    for name, values in step.items():
      window[name][moved] = np.roll(window[name][moved], -1, axis=1)
      window[name][moved, -1] = values[moved]
    self._count = np.where(moved, np.minimum(self._count + 1, self._n), self._count)

    last = np.asarray(next_timestep.step_type) == dm_env.StepType.LAST
    # Slot s starts a (n - s)-step transition ending now: emit all of an ended episode's pending
    # steps, and otherwise the oldest one once its n steps are complete.
    slots = np.arange(self._n)
    pending = slots[None] >= self._n - self._count[:, None]
    emit = moved[:, None] & np.where(last[:, None], pending,
                                     (self._count[:, None] == self._n) & (slots[None] == 0))
    if emit.any():
      self._table.add(self._transitions(emit, next_observation))
    self._count[moved & last] = 0
    self._observation, self._last = next_observation, last

  def _transitions(self, emit, next_observation):
    """Returns the transitions that start at the `emit` slots and end at the current step."""
    reward, discount = self._window['reward'], self._window['discount']
    returns, bootstrap = reward.copy(), discount.copy()
    for s in reversed(range(self._n - 1)):  # R_s = r_s + gamma d_s R_s+1, D_s = gamma d_s D_s+1.
      returns[:, s] += self._gamma * discount[:, s] * returns[:, s + 1]
      bootstrap[:, s] *= self._gamma * bootstrap[:, s + 1]
    env, slot = np.nonzero(emit)
    return Transitions(observation=self._window['observation'][env, slot],
                       action=self._window['action'][env, slot], reward=returns[env, slot],
                       discount=bootstrap[env, slot], next_observation=next_observation[env])
