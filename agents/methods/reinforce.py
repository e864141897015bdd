"""`reinforce`: the original study's method, REINFORCE with a value baseline, and its settings."""

from agents import adders
from agents.experiments import overrides
from agents.experiments.builder import Builder
from agents.learners import reinforce

NAME = 'reinforce'
HELP = 'REINFORCE with the original study\'s settings'
TASKS = None
PRESET = dict(hidden=(32, 32, 32), activation='relu')
# --overlap: the learner updates on one rollout while the actor collects the next.
OVERLAPS = True
# --init_policy starts the run from a policy file's network (training.initialize_policy).
FINE_TUNES = True
CONTROLLERS = {}


def builder(config):
  settings = overrides.settings(config, reinforce.ReinforceConfig())

  def make_learner(network, unused_control_steps):
    # One update per batch of `batch_size` steps, over all environments.
    adder = adders.RolloutAdder(max(1, settings.batch_size // config.num_envs))
    return reinforce.ReinforceLearner(network, adder, settings, seed=config.seed), adder
  return Builder(settings, make_learner)
