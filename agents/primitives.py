"""Frozen walking primitives, evaluated together, and the environment a selector acts in.

This module is free of torch: environment worker processes import it to run the primitives next
to their environments. `StackedPrimitives` holds K policies of one architecture as stacked numpy
weights, so one batched forward pass gives all K actions. `SelectorEnvironment` turns a goto
environment into one whose action is a choice (do nothing, or primitive 1..K) and a scale in
[0, 1], held for `act_every` control steps, and whose observation adds the command in the world
frame.
"""

import dm_env
from dm_env import specs
import numpy as np

# The world heading (radians) each primitive task walks along.
PRIMITIVE_HEADINGS = {'walk_pos_x': 0.0, 'walk_neg_x': np.pi, 'walk_pos_y': np.pi / 2,
                      'walk_neg_y': -np.pi / 2}
PRIMITIVE_TASKS = tuple(PRIMITIVE_HEADINGS)
DO_NOTHING = 0  # Choice 0 is the zero action; choice i >= 1 runs primitive i - 1.

def flatten_observation(observation, keys):
  """Concatenates the `keys` of a (possibly batched) observation dict into one float32 array."""
  parts = [np.asarray(observation[k], dtype=np.float32) for k in keys]
  if parts[0].ndim <= 1:
    return np.concatenate([p.reshape(-1) for p in parts])
  return np.concatenate([p.reshape(p.shape[0], -1) for p in parts], axis=-1)


_ACTIVATIONS = {'tanh': np.tanh, 'relu': lambda x: np.maximum(x, 0.0),
                'elu': lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0)))}


class StackedPrimitives:
  """K deterministic MLP policies with the same inputs and layer sizes, as stacked weights.

  Args:
    names: K names (the primitives' task names).
    obs_keys: The observation keys all K policies read, in order.
    mean, std: [K, D] observation normalisers; inputs are clipped to +-clip after scaling.
    layers: [(W [K, in, out], b [K, 1, out]), ...], the last one linear.
    activation: Hidden activation name.
  """

  def __init__(self, names, obs_keys, mean, std, layers, activation, clip=10.0):
    self.names = tuple(names)
    self.obs_keys = tuple(obs_keys)
    self._mean = np.asarray(mean, np.float32)[:, None]
    self._std = np.asarray(std, np.float32)[:, None]
    self._layers = [(np.asarray(w, np.float32), np.asarray(b, np.float32)) for w, b in layers]
    self._activation = _ACTIVATIONS[activation]
    self._clip = clip
    if not len(self.names) == self._mean.shape[0] == self._layers[0][0].shape[0]:
      raise ValueError('names, normalisers and weights disagree on the number of primitives.')

  def __len__(self):
    return len(self.names)

  @property
  def action_size(self):
    return self._layers[-1][0].shape[-1]

  def actions(self, observation):
    """All K primitives' actions, [K, B, A] within [-1, 1] ([K, A] for a single observation)."""
    flat = flatten_observation(observation, self.obs_keys)
    single = flat.ndim == 1
    flat = flat[None] if single else flat
    x = np.clip((flat[None] - self._mean) / self._std, -self._clip, self._clip)  # [K, B, D]
    for w, b in self._layers[:-1]:
      x = self._activation(x @ w + b)
    w, b = self._layers[-1]
    out = np.clip(x @ w + b, -1.0, 1.0).astype(np.float64)
    return out[:, 0] if single else out


def with_world_command(observation):
  """`observation` plus 'world_command': the egocentric command rotated into the world frame.

  The primitives walk along world directions, so this is what a selector chooses from; an MLP
  would otherwise have to learn the product of the torso's rotation and the command. It is
  computed from the observation alone, so it works on any stock goto time step.
  """
  orientation = np.asarray(observation['torso_orientation'])
  command = np.asarray(observation['command'])
  cos, sin = orientation[..., 0], orientation[..., 3]  # Yaw from the rotation matrix (row-major).
  norm = np.sqrt(cos ** 2 + sin ** 2) + 1e-9
  cos, sin = cos / norm, sin / norm
  x, y = command[..., 0], command[..., 1]
  world = np.stack([cos * x - sin * y, sin * x + cos * y], -1)
  return dict(observation, world_command=world)


def decode(action, num_primitives):
  """(primitive index or None for "do nothing", scale in [0, 1]) from a selector action."""
  choice = int(np.clip(np.rint(action[0]), 0, num_primitives))
  scale = float(np.clip(action[1], 0.0, 1.0))
  return (None if choice == DO_NOTHING else choice - 1), scale


def compose(primitive_actions, action):
  """The control a selector action means: scale times the chosen primitive's action, or zero."""
  index, scale = decode(action, len(primitive_actions))
  if index is None:
    return np.zeros_like(primitive_actions[0])
  return scale * primitive_actions[index]


class SelectorEnvironment(dm_env.Environment):
  """A dm_env environment whose action picks and scales a primitive for `act_every` steps.

  The reward is the mean of the inner rewards (so it stays in [0, 1]) and the discount their
  product: a fall ends the episode with discount 0 as before. `control_steps` is how many inner
  control steps the last step took (fewer than `act_every` when the episode ended inside it), so
  reward * control_steps is the inner return and budgets can be counted in control steps.
  """

  def __init__(self, environment, primitives, act_every=1):
    if act_every < 1:
      raise ValueError(f'act_every must be at least 1, got {act_every}.')
    self._environment = environment
    self._primitives = primitives
    self._act_every = act_every
    self._timestep = None
    self.control_steps = 0

  @property
  def physics(self):
    return self._environment.physics

  @property
  def task(self):
    return self._environment.task

  def control_timestep(self):
    return self._environment.control_timestep() * self._act_every

  def reset(self):
    self._timestep = self._environment.reset()
    self.control_steps = 0
    return self._with_world_command(self._timestep)

  def _with_world_command(self, timestep):
    return timestep._replace(observation=with_world_command(timestep.observation))

  def step(self, action):
    if self._timestep is None or self._timestep.last():
      return self.reset()
    total, discount = 0.0, 1.0
    for self.control_steps in range(1, self._act_every + 1):
      control = compose(self._primitives.actions(self._timestep.observation), action)
      self._timestep = self._environment.step(control)
      total += self._timestep.reward
      discount *= self._timestep.discount
      if self._timestep.last():
        break
    return self._with_world_command(
        self._timestep._replace(reward=total / self.control_steps, discount=discount))

  def observation_spec(self):
    return dict(self._environment.observation_spec(),
                world_command=specs.Array((2,), np.float64, name='world_command'))

  def action_spec(self):
    k = len(self._primitives)
    return specs.BoundedArray((2,), np.float64, minimum=[0.0, 0.0], maximum=[float(k), 1.0],
                              name='choice_and_scale')

  def close(self):
    self._environment.close()
