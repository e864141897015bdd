"""Frozen walking primitives, evaluated together as stacked numpy weights.

This module is free of torch: environment worker processes import it to run the primitives next
to their environments. `StackedPrimitives` holds K policies of one architecture as stacked numpy
weights, so one batched forward pass gives all K actions. `compose` is what a selector's action
makes of those actions, alike in its training environment and in its policy file.
"""

import numpy as np

from agents.envs import observations
import locogen_suite

# The primitive tasks, one per world heading the suite names.
PRIMITIVE_TASKS = tuple(locogen_suite.HEADINGS)

DO_NOTHING = 0  # A selector's choice 0 is the zero action; choice i >= 1 runs primitive i - 1.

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
    headings: Optional K world headings (radians, or None), one per primitive: a primitive with
      one is commanded along it (`policies.FixedHeading`), whatever the observed command.
  """

  def __init__(self, names, obs_keys, mean, std, layers, activation, clip=10.0, headings=None):
    self.names = tuple(names)
    self._headings = None if headings is None or all(h is None for h in headings) else tuple(
        None if h is None else np.array([np.cos(h), np.sin(h)]) for h in headings)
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
    if self._headings is None:
      flat = observations.flatten(observation, self.obs_keys)
      single = flat.ndim == 1
      flat = (flat[None] if single else flat)[None]
    else:  # Each primitive sees its own command: flattened once per primitive.
      single = np.ndim(observation['torso_orientation']) == 1
      flat = np.stack([observations.flatten(
          observation if direction is None else
          observations.with_heading_command(observation, direction), self.obs_keys)
                       for direction in self._headings])
      flat = flat[:, None] if single else flat
    x = np.clip((flat - self._mean) / self._std, -self._clip, self._clip)  # [K, B, D]
    for w, b in self._layers[:-1]:
      x = self._activation(x @ w + b)
    w, b = self._layers[-1]
    out = np.clip(x @ w + b, -1.0, 1.0).astype(np.float64)
    return out[:, 0] if single else out

  @classmethod
  def from_policies(cls, policy_functions):
    """Stacks `{task: PolicyFunction or FixedHeading}` of one Gaussian architecture (see
    `agents.load_policy`)."""
    names = list(policy_functions)
    # A primitive of a fixed heading (policies.FixedHeading) is its network and that heading.
    headings = [getattr(policy_functions[n], 'heading', None) for n in names]
    modules = [policy_functions[n].policy for n in names]
    modules = [m.policy if h is not None else m for m, h in zip(modules, headings)]
    configs = {(m.config.obs_keys, m.config.hidden, m.config.activation) for m in modules}
    if len(configs) != 1 or any(not hasattr(m.mean, 'hidden') for m in modules):
      raise ValueError(f'Primitives must be Gaussian policies of one architecture, got {configs}.')
    as_array = lambda tensor: tensor.detach().float().numpy()
    mean = np.stack([as_array(m.normalizer.mean) for m in modules])
    # The same float32 operations as the policies' own normaliser, so the actions match bit for bit.
    std = np.stack([as_array((m.normalizer.var.float() + 1e-8).sqrt()) for m in modules])
    linears = [list(m.mean.hidden) + [m.mean.out] for m in modules]
    layers = [(np.stack([as_array(ls[i].weight).T for ls in linears]),
               np.stack([as_array(ls[i].bias)[None] for ls in linears]))
              for i in range(len(linears[0]))]
    first = modules[0]
    return cls(names, first.config.obs_keys, mean, std, layers, first.config.activation,
               first.normalizer.clip, headings)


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
