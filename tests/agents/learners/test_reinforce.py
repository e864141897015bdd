"""agents/learners/reinforce.py: REINFORCE learns the reach task far beyond random."""

import pytest
import torch

from agents import actors
from agents import adders
from agents import agent as agent_lib
from agents import environment_loop
from agents import networks
from agents import policies
from agents.envs import vector_env
from agents.learners import reinforce
from tests import fake_envs
from tests.agents.helpers import mean_return as _mean_return
from tests.agents.helpers import reach_network as _reach_network


def test_reinforce_learns_reach_far_beyond_random():
  torch.manual_seed(0)
  config = reinforce.ReinforceConfig(learning_rate=1e-2, batch_size=400)
  adder = adders.RolloutAdder(config.batch_size // 8)
  learner = reinforce.ReinforceLearner(_reach_network(), adder, config)
  actor = actors.GaussianActor(networks.GaussianPolicy(learner.network_config), learner, adder)
  actor.update()
  env = vector_env.batched(fake_envs.make_reach, 8)
  environment_loop.EnvironmentLoop(env, agent_lib.Agent(actor, learner, adder)).run(
      num_steps=10_000)
  assert learner.num_updates == 26
  # Random scores about 9.5 of 20; three seeds reached 17.6 to 18.5.
  assert _mean_return(policies.PolicyFunction(learner.policy, {})) > 15


def test_the_policy_gradient_loss_of_a_hand_worked_case():
  # Advantages 1, 2, 3 normalise to -1, 0, 1 (std 1): L = -mean(-1 * -1 + 0 + -3 * 1) = 2 / 3.
  loss = reinforce.policy_gradient_loss(torch.tensor([-1.0, -2.0, -3.0]),
                                        torch.tensor([1.0, 2.0, 3.0]))
  assert float(loss) == pytest.approx(2 / 3, rel=1e-6)
  # Raising the log-probability of the better action lowers the loss.
  better = reinforce.policy_gradient_loss(torch.tensor([-1.0, -2.0, -2.5]),
                                          torch.tensor([1.0, 2.0, 3.0]))
  assert float(better) < float(loss)
