"""An actor that samples from a Gaussian policy and hands its experience to an adder."""

import numpy as np
import torch

from agents import core
from agents.envs import observations


class GaussianActor(core.Actor):
  """Acts with a `GaussianPolicy` on batched observations; pulls weights from a variable source.

  Actions sent to the environment are clipped to the action spec; the adder stores the unclipped
  sample, whose log-probability the learner needs.
  """

  def __init__(self, policy, variable_source=None, adder=None, action_spec=None,
               deterministic=False, generator=None):
    """`generator`: a torch.Generator the samples are drawn from (None: torch's global one),
    for an actor whose learner draws from the global one in another thread."""
    self._policy = policy
    self._generator = generator
    self._keys = policy.config.obs_keys
    self._variable_source = variable_source
    self._adder = adder
    self._deterministic = deterministic
    low, high = ((-1.0, 1.0) if action_spec is None else (action_spec.minimum, action_spec.maximum))
    self._low, self._high = np.asarray(low, np.float32), np.asarray(high, np.float32)
    self._sample = None
    self._extras = None
    # Training mode (noise injection on, when configured) unless acting deterministically.
    self._policy.train(not deterministic)

  @torch.no_grad()
  def select_action(self, observation):
    flat = observations.flatten(observation, self._keys)
    obs = torch.from_numpy(flat)
    if self._deterministic:
      action = self._policy(obs).numpy()
      log_prob = np.zeros(action.shape[:-1], np.float32)
    else:
      sample, log_prob = (self._policy.sample(obs) if self._generator is None else
                          self._policy.sample(obs, generator=self._generator))
      action, log_prob = sample.numpy(), log_prob.numpy()
    self._sample = action
    self._extras = {'observation': flat, 'log_prob': log_prob}
    return np.clip(action, self._low, self._high)

  def observe_first(self, timestep):
    if self._adder is not None:
      self._adder.add_first(timestep)

  def observe(self, action, next_timestep):
    if self._adder is not None:
      extras = dict(self._extras, next_observation=next_timestep.observation)
      self._adder.add(self._sample, next_timestep, extras)

  def update(self, wait=False):
    if self._variable_source is not None:
      [state] = self._variable_source.get_variables(['policy'])
      self._policy.load_state_dict(state)
