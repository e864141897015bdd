"""A training run's settings: `TrainConfig`, the method's recipe, preset and run folder resolved into
it once (`resolved`) and the checks of what goes together (`check`). A learner's settings with the run's
`--learner=name=value` overrides are `overrides.settings`, which the methods import without the
registry."""

import dataclasses
import os

from agents import registry
from agents.envs import ray_env
from agents.experiments import run_directory


@dataclasses.dataclass
class TrainConfig:
  """One training run. Fields left as None take the method's preset."""
  task: str = 'walk_pos_x'
  domain: str = 'locogen_ant'
  agent: str = 'ppo'
  num_steps: int = 6_000_000
  num_envs: int = 64
  num_workers: int = 2
  seed: int = 0
  workdir: str = ''
  resume: bool = False
  noise_obs: float = 0.0
  noise_hidden: float = 0.0
  hidden: tuple = None
  activation: str = None
  checkpoint_interval: float = 60.0  # Seconds; a kill -9 loses at most this much training.
  eval_episodes: int = 20  # Deterministic evaluation episodes at the end (0: none).
  task_kwargs: dict = dataclasses.field(default_factory=dict)
  primitives: str = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                 'pretrained')
  act_every: int = 3  # Control steps each selector choice is held for.
  # Overrides of the method's or learner's config (e.g. PPOConfig), e.g. {'num_epochs': 10}.
  learner_overrides: dict = dataclasses.field(default_factory=dict)
  # Where the environments run: 'local' (num_workers processes) or 'ray' (num_actors Ray
  # actors; None: one per CPU of the cluster). ray_address '' starts a local Ray; 'auto' joins.
  actors: str = 'local'
  num_actors: int = None
  ray_address: str = ''
  # A policy file whose network the run starts from (on-policy methods: ppo, flat); '' for none.
  init_policy: str = ''
  # With init_policy: the exploration log-std the fine-tuning starts from; None keeps the file's.
  init_log_std: float = None
  # On-policy methods: update on one rollout while collecting the next (agent.OverlappingAgent),
  # at a policy lag of one update.
  overlap: bool = False
  # A named recipe of the method (its RECIPES): the fields it names, where this config leaves
  # them at their defaults, and its learner overrides under those given here.
  recipe: str = ''


def _recipe(config, method):
  """The fields that `config`'s recipe changes (see TrainConfig.recipe), learner_overrides
  included; ValueError for an unknown recipe."""
  if not config.recipe:
    return {}
  recipes = getattr(method, 'RECIPES', {})
  if config.recipe not in recipes:
    raise ValueError(f'--agent={config.agent} has no recipe {config.recipe!r}; its recipes: '
                     f'{sorted(recipes) or "none"}.')
  recipe = dict(recipes[config.recipe])
  learner = recipe.pop('learner', {})
  defaults = TrainConfig()
  changes = {name: value for name, value in recipe.items()
             if getattr(config, name) == getattr(defaults, name)}
  return dict(changes, learner_overrides=dict(learner, **config.learner_overrides))


def with_recipe(config, method):
  """`config` with its recipe applied (see TrainConfig.recipe); ValueError for an unknown one.
  `method` is config.agent's module (`registry.method`)."""
  changes = _recipe(config, method)
  return dataclasses.replace(config, **changes) if changes else config


def resolved(config, method):
  """`config` with its recipe, then the method's preset, filled in where the config leaves
  them (num_envs, num_steps and init_policy where they are TrainConfig's defaults), and its
  workdir (default runs/TASK_AGENT_sSEED): the one config a run reads. `method` is
  config.agent's module (`registry.method`), looked up once by the caller."""
  fields = dict(vars(config), **_recipe(config, method))  # The recipe first, then the preset.
  preset = method.PRESET
  defaults = TrainConfig()
  sizes = {name: preset[name] for name in ('num_envs', 'num_steps', 'init_policy')
           if name in preset and fields[name] == getattr(defaults, name)}
  workdir = fields['workdir'] or run_directory.default_path(fields['task'], fields['agent'],
                                                            fields['seed'])
  return dataclasses.replace(
      config, **dict(fields, **sizes, hidden=tuple(fields['hidden'] or preset.get('hidden', ())),
                     activation=fields['activation'] or preset.get('activation'),
                     learner_overrides=dict(preset.get('learner', {}),
                                            **fields['learner_overrides']),
                     workdir=workdir))


def check_actors(config):
  """ValueError unless `config`'s actors, num_actors and ray_address go together."""
  if config.actors not in ('local', 'ray'):
    raise ValueError(f"--actors must be 'local' or 'ray', got {config.actors!r}.")
  if config.actors == 'local':
    if config.num_actors is not None or config.ray_address:
      raise ValueError('--num_actors and --ray_address are for --actors=ray; local runs take '
                       '--num_workers.')
    return
  if config.num_actors is not None and config.num_actors < 1:
    raise ValueError(f'--num_actors must be at least 1, got {config.num_actors}.')
  try:
    ray_env.ray_module()
  except ImportError as e:
    raise ValueError(str(e)) from None


def runs_on_ray(method):
  """Whether a method's run takes --actors=ray: a builder's environments always can."""
  return callable(getattr(method, 'builder', None)) or getattr(method, 'RAY', False)


def check(config, method):
  """ValueError unless `method`, config.agent's module (`registry.method`), takes the task and
  flags of `config`, with the valid choices."""
  check_actors(config)
  if method.TASKS is not None and config.task not in method.TASKS:
    raise ValueError(f'--agent={config.agent} runs on the tasks {list(method.TASKS)}, not '
                     f'{config.task!r}; train primitives with --agent=ppo.')
  for flag, given, ability, kind in (('--init_policy', config.init_policy, 'FINE_TUNES', ''),
                                     ('--overlap', config.overlap, 'OVERLAPS', 'on-policy ')):
    if given and not getattr(method, ability, False):
      able = [name for name, module in registry.methods().items()
              if getattr(module, ability, False)]
      raise ValueError(f'{flag} is for the {kind}agents {able}, not {config.agent}.')
  if config.actors == 'ray' and not runs_on_ray(method):
    able = [name for name, module in registry.methods().items() if runs_on_ray(module)]
    raise ValueError(f'--actors=ray is for the agents {able}, not {config.agent}, which runs '
                     'in this process.')
  if config.eval_episodes < 0:
    raise ValueError(f'--eval_episodes must be 0 or more, got {config.eval_episodes}.')
  if config.init_log_std is not None and not config.init_policy:
    raise ValueError('--init_log_std needs --init_policy: it resets the loaded policy\'s '
                     'exploration.')
