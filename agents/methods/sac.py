"""`sac`: one policy trained off-policy with Soft Actor-Critic, from a replay table.

It acts in the same batched environments and EnvironmentLoop as PPO. Every environment step
adds one transition per environment to the replay table (`adders.ReplayAdder`); the learner then
makes the updates that the update-to-data ratio `utd` owes (`learners.sac`). Its policy file is
of kind 'squashed_gaussian' (`policies.squashed_gaussian`): the deterministic action is tanh of
the mean.
"""

import dataclasses

from agents import adders
from agents import agent as agent_lib
from agents import policies
from agents.experiments import overrides
from agents.experiments import training
from agents.experiments.builder import Builder
from agents.learners import sac

NAME = 'sac'
HELP = 'Soft Actor-Critic, off-policy from a replay table'
TASKS = None
PRESET = dict(hidden=sac.SACConfig().hidden, activation='relu')
CONTROLLERS = {}
# One thread: on a quiet machine two run 27% more steps/s (benchmarks/off_policy_speed.py: 328
# against 258), but when other work loads the cores two make each update 10-15x slower
# (measured: 50-80 ms against 5.6 ms).
NUM_THREADS = 1


def builder(config):
  settings = overrides.settings(
      config, dataclasses.replace(sac.SACConfig(), hidden=tuple(config.hidden)))
  radius = training.stop_radius(config)

  def make_learner(network, unused_control_steps):
    table = adders.ReplayTable(settings.replay_capacity, network.obs_dim, network.action_dim)
    adder = adders.ReplayAdder(table, network.obs_keys, settings.n_step, settings.discount)
    return sac.SACLearner(network, table, settings, seed=config.seed), adder

  def make_agent(learner, adder, unused_action_spec, run):
    def make(on_update):
      # A resumed run refills its new, empty table with the restored policy, not at random.
      warmup = settings.warmup_steps if run.start_steps is None else 0
      actor = sac.SACActor(sac.SquashedGaussianPolicy(learner.network_config,
                                                      settings.log_std_bounds),
                           variable_source=learner, adder=adder, warmup_steps=warmup,
                           seed=config.seed)
      actor.update()
      return agent_lib.Agent(actor, learner, on_update=on_update)
    return make

  return Builder(
      settings, make_learner, make_agent=make_agent,
      save_policy=lambda path, policy, metadata: policies.squashed_gaussian.save(
          path, policy, metadata, radius),
      network=lambda network: dataclasses.replace(network, hidden=tuple(settings.hidden),
                                                  activation='relu'),
      describe=lambda settings: {'learner': settings.to_dict()}, num_threads=NUM_THREADS)
