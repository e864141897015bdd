"""`ppo`: one Gaussian policy trained with PPO on the task; the primitives are trained so."""

from agents import adders
from agents.experiments import overrides
from agents.experiments.builder import Builder
from agents.learners import ppo

NAME = 'ppo'
HELP = 'PPO on the task (how the primitives are trained)'
TASKS = None
PRESET = dict(hidden=(128, 128), activation='tanh')
# A walk_pos_x policy in ten minutes on 2 cores (benchmarks/time_to_walk.py, docs/results.md):
# a 64x64 network learned twice as fast per step as 128x128, and 256 environments of 16 steps a
# rollout amortise the acting; the std floor ended its falls.
RECIPES = {
    'walk_in_ten_minutes': dict(num_envs=256, num_steps=5_000_000, hidden=(64, 64),
                                learner=dict(rollout_length=16, min_action_std=0.2)),
}
# --overlap: the learner updates on one rollout while the actor collects the next.
OVERLAPS = True
# --init_policy starts the run from a policy file's network (training.initialize_policy).
FINE_TUNES = True
# The joystick's controller, goto_command.pt, is the command method's (agents/methods/command.py).
CONTROLLERS = {}


def learner_factory(config, settings, make_policy=None):
  """`make_learner` of a builder: PPO with `settings` and its learning rate annealed to 0 over
  the run's budget of control steps."""
  def make_learner(network, control_steps_per_step):
    adder = adders.RolloutAdder(settings.rollout_length)
    steps_per_update = settings.rollout_length * config.num_envs * control_steps_per_step
    extra = {} if make_policy is None else {'make_policy': make_policy}
    learner = ppo.PPOLearner(network, adder, settings, seed=config.seed,
                             total_updates=max(1, config.num_steps // steps_per_update), **extra)
    return learner, adder
  return make_learner


def builder(config):
  settings = overrides.settings(config, ppo.PPOConfig())
  return Builder(settings, learner_factory(config, settings))
