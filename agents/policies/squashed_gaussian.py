"""The 'squashed_gaussian' kind: a SAC actor's file, one network written as a 'gaussian' file is.

The deterministic action is tanh of the mean (`learners.sac.SquashedGaussianPolicy`, the network
that `--agent=sac` trains); the file holds its NetworkConfig and weights.
"""

from agents.learners import sac
from agents.policies import file_format
from agents.policies import kinds

KIND = 'squashed_gaussian'


def save(path, policy, metadata=None, stop_at_goal=None):
  """Writes a SquashedGaussianPolicy (see `file_format.save_network_policy`)."""
  file_format.save_network_policy(path, KIND, policy, metadata, stop_at_goal)


def load(path, state):
  return file_format.load_network_policy(path, state, sac.SquashedGaussianPolicy)


kinds.register(KIND, load)
