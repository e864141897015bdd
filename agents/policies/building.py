"""Rebuilding a policy file's network: its NetworkConfig and weights, checked before anything is
allocated.

A network is first built on torch's meta device, which allocates nothing: its size is checked
against `MAX_PARAMETERS` and each weight's shape against the file's before the real one is built.
"""

import math

import torch

from agents import networks
from agents.policies.fields import field, is_count, is_dict, is_number
from agents.utils import checkpointing

_ACTIVATIONS = ('tanh', 'relu', 'elu')
# The largest network a policy file may hold, in values (weights, biases and the normaliser's
# statistics): 16 MB of float32, as many as one 2048x2048 layer. The pretrained networks hold
# 7k-22k, a 256x256 SAC policy 78k.
MAX_PARAMETERS = 1 << 22
MAX_HIDDEN_LAYERS = 16  # Each is a module even on the meta device; the pretrained have 2.


def network_config(path, state):
  """The NetworkConfig in the file's `network_config`, each field checked."""
  values = field(path, state, 'network_config', is_dict, 'a dict of the network\'s settings')
  where = 'network_config.'
  check = lambda name, valid, expected, **kw: field(path, values, name, valid, expected,
                                                    where=where, **kw)
  check('obs_keys', lambda v: isinstance(v, (list, tuple)) and v and
        all(isinstance(k, str) for k in v), 'a list of observation names')
  check('obs_dim', is_count, 'a positive int')
  check('action_dim', is_count, 'a positive int')
  check('hidden', lambda v: isinstance(v, (list, tuple)) and len(v) <= MAX_HIDDEN_LAYERS and
        all(map(is_count, v)), f'a list of at most {MAX_HIDDEN_LAYERS} positive layer sizes '
        '(MAX_HIDDEN_LAYERS in agents/policies/building.py)')
  check('activation', lambda v: v in _ACTIVATIONS, f'one of {list(_ACTIVATIONS)}')
  for name in ('noise_obs', 'noise_hidden'):
    check(name, lambda v: is_number(v) and v >= 0, 'a finite std >= 0', default=0.0)
  check('init_log_std', is_number, 'a finite number', default=-0.5)
  try:
    return networks.NetworkConfig.from_dict(values)
  except TypeError as e:
    raise checkpointing.CheckpointError(f'{path!r} has an invalid network_config: {e}.') from e


def _mismatch(path, error):
  reason = (str(error).strip().splitlines() or [''])[0][:200]
  return checkpointing.CheckpointError(
      f'{path!r}: its state_dict does not match its network_config ({reason}).')


def _check_shapes(path, config, weights, module_class, kwargs):
  """Refuses a network past MAX_PARAMETERS, or weights of other shapes, before building it."""
  try:
    with torch.device('meta'):  # Shapes only: the sizes the file declares allocate nothing.
      shapes = {key: tuple(value.shape)
                for key, value in module_class(config, **kwargs).state_dict().items()}
  except (KeyError, TypeError, ValueError, RuntimeError) as e:
    raise _mismatch(path, e) from e
  size = sum(math.prod(shape) for shape in shapes.values())
  if size > MAX_PARAMETERS:
    raise checkpointing.CheckpointError(
        f'{path!r}: network_config.hidden {list(config.hidden)} (with obs_dim {config.obs_dim}) '
        f'makes a network of {size:,} parameters, past the limit of {MAX_PARAMETERS:,} '
        '(MAX_PARAMETERS in agents/policies/building.py).')
  for key in list(shapes) + [key for key in weights if key not in shapes]:
    value = weights.get(key)
    if key not in shapes:
      problem = 'is not in the network its network_config makes'
    elif not isinstance(value, torch.Tensor):
      found = 'absent' if value is None else f'a {type(value).__name__}'
      problem = f'is {found}, not a tensor of shape {shapes[key]}'
    elif value.shape != shapes[key]:
      problem = (f'is shape {tuple(value.shape)}, but its network_config makes it shape '
                 f'{shapes[key]}')
    else:
      continue
    raise checkpointing.CheckpointError(f'{path!r}: state_dict[{key!r}] {problem}.')


def build(path, state, module_class, **kwargs):
  """`module_class(config, **kwargs)` with the file's network config and weights, in eval mode."""
  config = network_config(path, state)
  weights = field(path, state, 'state_dict', is_dict, 'a dict of tensors')
  _check_shapes(path, config, weights, module_class, kwargs)
  try:
    module = module_class(config, **kwargs)
    module.load_state_dict(weights)
  except (KeyError, TypeError, ValueError, RuntimeError) as e:
    raise _mismatch(path, e) from e
  return module.eval()
