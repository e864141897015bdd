"""The methods `run.py --agent=NAME` knows, and what each one declares.

A method is one module in `agents/methods/` (or anywhere on the path) with:
  NAME          its --agent name;
  HELP          one line for run.py's --help;
  TASKS         the tasks it trains on (None: any);
  PRESET        TrainConfig fields it changes by default, e.g. {'hidden': (64, 64)} (hidden,
                activation, learner overrides, num_envs, num_steps and init_policy);
  CONTROLLERS   {label: file name}: its committed controllers, which compare.py runs when the
                file is in --pretrained;
  builder(config) -> experiments.builder.Builder, for a learning method: its learner and adder,
                actor and policy file, which `experiments.training.run_builder` runs; or
  Learner       for a phased method, an `experiments.phased.Learner`: its phases and what one
                does, which `experiments.phased.run_phases` runs (restore, progress, logs,
                checkpoints, the policy file); or, for a method with a procedure of its own,
  procedure(config, run, progress) -> the path of the policy file it wrote;
and optionally FINE_TUNES = True where its runs can start from --init_policy, OVERLAPS = True
where its learner can update while its actor collects (--overlap), RAY = True where its
phased Learner runs on Ray actors with --actors=ray (a builder's environments always can), and
  RECIPES       {name: TrainConfig fields, with 'learner' for learner overrides}: named
                recipes, chosen with --recipe=NAME (TrainConfig.recipe).
A policy-file kind of a method's own is not declared here: it is registered beside its loader
(`policies.kinds.register(KIND, load)`, as agents/policies/selector.py does), so that loading a
file imports no method. Adding a method is one module and one line in `_MODULES`. Methods kept
outside this repository are named in the environment variable LOCOGEN_METHODS (comma-separated
module names), and the modules of their kinds in LOCOGEN_POLICY_KINDS, so that run.py,
evaluate.py and compare.py find them without being edited.

Modules are imported on first use, so that importing `agents` (as environment workers do) costs
nothing.
"""

import importlib
import os

_MODULES = (
    'agents.methods.ppo',
    'agents.methods.reinforce',
    'agents.methods.flat',
    'agents.methods.selector',
    'agents.methods.steer',
    'agents.methods.block_alternate',
    'agents.methods.block_alternate_to',
    'agents.methods.sac',
    'agents.methods.distill',
    'agents.methods.distill_seeded',
    'agents.methods.takeover',
    'agents.methods.command',
)
EXTRA_METHODS_VARIABLE = 'LOCOGEN_METHODS'
_REQUIRED = ('NAME', 'HELP', 'TASKS', 'PRESET', 'CONTROLLERS')

_methods = None


def _module_names():
  extra = os.environ.get(EXTRA_METHODS_VARIABLE, '')
  return _MODULES + tuple(name.strip() for name in extra.split(',') if name.strip())


def methods():
  """{name: module} of every registered method, in registration order."""
  global _methods
  if _methods is None:
    found = {}
    for module_name in _module_names():
      module = importlib.import_module(module_name)
      missing = [attribute for attribute in _REQUIRED if not hasattr(module, attribute)]
      if not any(hasattr(module, entry) for entry in ('builder', 'Learner', 'procedure')):
        missing.append('builder, Learner or procedure')
      if missing:
        raise ImportError(f'Method module {module_name} lacks {missing}; see '
                          'agents/registry.py.')
      if module.NAME in found:
        raise ImportError(f'Two method modules are named {module.NAME!r}: '
                          f'{found[module.NAME].__name__} and {module_name}.')
      found[module.NAME] = module
    _methods = found
  return _methods


def names():
  return tuple(methods())


def method(name):
  """The method module called `name`; raises ValueError listing the valid names."""
  registered = methods()
  if name not in registered:
    raise ValueError(f'Unknown agent {name!r}; valid agents: {list(registered)}.')
  return registered[name]


def controllers():
  """{label: file name} of every method's committed controllers, for compare.py."""
  return {label: filename for module in methods().values()
          for label, filename in module.CONTROLLERS.items()}
