"""A method's or learner's settings with the run's `--learner=name=value` overrides.

Apart from config.py, which reads the method registry: the methods import this, and the registry
imports the methods.
"""

import dataclasses


def override(config, overrides):
  """Returns dataclass `config` with fields replaced by `overrides` (name -> value or string)."""
  fields = {f.name: f for f in dataclasses.fields(config)}
  values = {}
  for name, value in overrides.items():
    if name not in fields:
      raise ValueError(f'Unknown {type(config).__name__} field {name!r}; valid fields: '
                       f'{sorted(fields)}.')
    kind = type(getattr(config, name))
    try:
      if kind is tuple:  # Layer sizes, written 256x256 since --learner splits at commas.
        value = tuple(int(v) for v in str(value).replace(',', 'x').split('x') if v)
      if kind is bool and isinstance(value, str):
        if value.lower() not in ('true', 'false', '1', '0'):
          raise ValueError(value)
        value = value.lower() in ('true', '1')
      values[name] = kind(value)
    except ValueError:
      raise ValueError(f'{name} must be a {kind.__name__}, got {value!r}.') from None
  return dataclasses.replace(config, **values)


def settings(config, defaults):
  """`defaults` (a method's or learner's config dataclass) with the run's learner overrides."""
  return override(defaults, config.learner_overrides)
