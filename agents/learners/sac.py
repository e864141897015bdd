"""Soft Actor-Critic with twin critics and automatic entropy tuning (Haarnoja et al. 2018).

Per update, on a batch (s, a, r, d, s') drawn uniformly from the replay table, with
a' ~ pi(.|s') and a~ ~ pi(.|s) reparameterised, alpha = exp(log_alpha):
  y          = r + gamma * d * (min_i Q'_i(s', a') - alpha * log pi(a'|s'))
  L_critic   = 0.5 * sum_i mean((Q_i(s, a) - y)^2)
  L_actor    = mean(alpha * log pi(a~|s) - min_i Q_i(s, a~))
  L_alpha    = -mean(log_alpha * (log pi(a~|s) + H_target))
  Q'         <- (1 - tau) Q' + tau Q
`d` is the table's discount (0 after a fall, gamma^(n-1) after n steps; see adders/replay.py).
The actor and alpha step on every `actor_every`-th update only, as in TD3.

Call `step()` once per step of the whole batch of environments. Every transition that reaches the
table after its first `warmup_steps` earns `utd` gradient updates, and `step()` makes the ones due:
with 32 environments and utd 1, 32 updates (fewer where environments only reset). Their batches
come from one gather; the two critics are one batched-matmul ensemble; the three losses share one
backward pass and one fused Adam step; matmuls run in bfloat16 (`matmul_precision`).
"""

import copy
import dataclasses
import math

import dm_env
import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from agents import core
from agents import networks
from agents.envs import observations

_HALF_LOG_TWO_PI = 0.5 * math.log(2 * math.pi)


@dataclasses.dataclass
class SACConfig:
  """SAC's hyperparameters; defaults as in the SAC paper and Stable-Baselines3, unless noted."""
  actor_learning_rate: float = 3e-4
  critic_learning_rate: float = 3e-4
  alpha_learning_rate: float = 3e-4
  batch_size: int = 256
  discount: float = 0.99
  tau: float = 0.005  # Polyak step of the target critics.
  utd: float = 1.0  # Gradient updates per transition added to the table (update-to-data ratio).
  # Transitions of uniformly random actions before the first update (CleanRL's learning_starts).
  warmup_steps: int = 5000
  hidden: tuple = (256, 256)
  initial_alpha: float = 1.0
  target_entropy: float = None  # None: -action_dim.
  reward_scale: float = 1.0
  n_step: int = 1
  replay_capacity: int = 1_000_000
  log_std_bounds: tuple = (-5.0, 2.0)
  # Critic updates per actor (and alpha) update, as TD3's delayed policy updates. Measured on
  # walk_pos_x at 100k steps: 0.29 m/s with 2, 0.21 m/s with 1 (one seed), for 24% less time.
  actor_every: int = 2
  # torch's float32 matmul precision while the learner updates: 'medium' multiplies in bfloat16
  # with float32 accumulation, as a TPU does by default; on CPUs with AMX units that makes the
  # matmuls 3.5x faster. 'highest' is plain float32. Acting is always plain float32.
  matmul_precision: str = 'medium'

  def to_dict(self):
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

  @classmethod
  def from_dict(cls, values):
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def network_config(obs_keys, obs_dim, action_dim, config=SACConfig()):
  """The `NetworkConfig` of a SAC policy: ReLU layers of `config.hidden`, no noise injection."""
  return networks.NetworkConfig(obs_keys=tuple(obs_keys), obs_dim=obs_dim, action_dim=action_dim,
                                hidden=tuple(config.hidden), activation='relu')


class SquashedGaussianPolicy(nn.Module):
  """A tanh-squashed Gaussian whose mean and log-std both come from the observation.

  It acts like `networks.GaussianPolicy`: `forward` is the deterministic action tanh(mean), in
  [-1, 1], and `sample` returns an action and its log-probability. The log-std is squashed into
  `log_std_bounds` with a tanh rather than clamped, so its gradient never vanishes at a bound.
  """

  def __init__(self, config: networks.NetworkConfig, log_std_bounds=(-5.0, 2.0)):
    super().__init__()
    self.config = config
    self.normalizer = networks.Normalizer(config.obs_dim)
    self.net = networks.NoisyMLP(config.obs_dim, config.hidden, 2 * config.action_dim,
                                 config.activation, config.noise_hidden, out_gain=0.01)
    self._low, self._high = (float(b) for b in log_std_bounds)

  def _heads(self, features):
    mean, log_std = self.net(features).chunk(2, dim=-1)
    log_std = self._low + 0.5 * (self._high - self._low) * (torch.tanh(log_std) + 1)
    return mean, log_std

  def forward(self, obs):
    """Returns the deterministic action tanh(mean)."""
    return torch.tanh(self._heads(self.normalizer(obs))[0])

  def sample(self, obs, noise=None):
    return self.sample_features(self.normalizer(obs), noise)

  def sample_features(self, features, noise=None):
    """Samples from normalised observations; `noise`, if given, is the standard normal draw."""
    mean, log_std = self._heads(features)
    if noise is None:
      noise = torch.randn_like(mean)
    u = mean + noise * log_std.exp()
    # log pi(a) = log N(u) - sum log(1 - tanh(u)^2), the last term written stably.
    log_prob = (-0.5 * noise.pow(2) - log_std - _HALF_LOG_TWO_PI
                - 2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1)
    return torch.tanh(u), log_prob


class TwinCritic(nn.Module):
  """`num` Q-networks held as one ensemble: each hidden layer is one batched matmul over them.

  The output layer is a multiply-and-sum rather than a matmul, so that it stays exact float32
  under the learner's reduced matmul precision (see `SACConfig.matmul_precision`).
  """

  def __init__(self, in_size, hidden, num=2):
    super().__init__()
    sizes = (in_size,) + tuple(hidden)
    self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
    for a, b in zip(sizes, sizes[1:] + (1,)):
      bound = 1 / math.sqrt(a)  # nn.Linear's default initialisation, per member.
      shape = (num, a, b) if b > 1 else (num, 1, a)  # The output layer: one row per member.
      self.weights.append(nn.Parameter(torch.empty(shape).uniform_(-bound, bound)))
      self.biases.append(nn.Parameter(torch.empty(num, 1, b).uniform_(-bound, bound)))
    self.num = num

  def forward(self, features, action, detach=False):
    """Returns [num, batch] Q-values; `detach` keeps gradients from the weights (for the actor)."""
    params = [(w.detach(), b.detach()) if detach else (w, b)
              for w, b in zip(self.weights, self.biases)]
    x = torch.cat([features, action], -1).expand(self.num, -1, -1)
    for w, b in params[:-1]:  # relu_ in place is safe: baddbmm's backward needs no output.
      x = torch.baddbmm(b, x, w).relu_()
    w, b = params[-1]
    return (x * w).sum(-1) + b.squeeze(-1)


class SACLearner(core.Learner):
  """Updates a `SquashedGaussianPolicy` and twin critics from a `ReplayTable`."""

  def __init__(self, network_config, table, config=SACConfig(), seed=0):
    self.network_config, self.config = network_config, config
    self._table = table
    torch.manual_seed(seed)
    self.policy = SquashedGaussianPolicy(network_config, config.log_std_bounds)
    self.critic = TwinCritic(network_config.obs_dim + network_config.action_dim, config.hidden)
    self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
    self.log_alpha = nn.Parameter(torch.tensor(math.log(config.initial_alpha)))
    self._target_entropy = float(-network_config.action_dim if config.target_entropy is None
                                 else config.target_entropy)
    # One optimiser for all three losses: each touches only its own parameters (see _update).
    # fused=True runs one kernel per step instead of a loop over parameters.
    self.optimizer = torch.optim.Adam(
        [{'params': self.critic.parameters(), 'lr': config.critic_learning_rate},
         {'params': self.policy.parameters(), 'lr': config.actor_learning_rate},
         {'params': [self.log_alpha], 'lr': config.alpha_learning_rate}], fused=True)
    self._critic_params = list(self.critic.parameters())
    self._target_params = list(self.target_critic.parameters())
    self._generator = np.random.default_rng(seed)
    self._torch_generator = torch.Generator().manual_seed(seed)
    self.num_updates = 0
    self._seen = 0  # The table's `num_added` at the last step.
    self._credit = 0.0  # Updates owed, with the fraction that a non-integer utd leaves.
    self._metrics = [torch.tensor(float('nan'))] * 6

  def step(self):
    """Makes every update that is due; returns the last one's metrics ({} when none was due)."""
    self._take_in_new_transitions()
    count = int(self._credit)
    if count <= 0:
      return {}
    self._credit -= count
    config = self.config
    batch = {k: torch.from_numpy(v) for k, v in
             self._table.sample((count, config.batch_size), self._generator).items()}
    with torch.no_grad():
      observation = self.policy.normalizer(batch['observation'])
      next_observation = self.policy.normalizer(batch['next_observation'])
      reward = batch['reward'] * config.reward_scale
      bootstrap = batch['discount'] * config.discount
    noise = torch.randn((2, count, config.batch_size, self.network_config.action_dim),
                        generator=self._torch_generator)
    precision = torch.get_float32_matmul_precision()
    torch.set_float32_matmul_precision(config.matmul_precision)
    try:
      for k in range(count):
        target = self._target(next_observation[k], reward[k], bootstrap[k], noise[0, k])
        update_actor = (self.num_updates + k) % config.actor_every == 0
        self._update(observation[k], batch['action'][k], target, noise[1, k], update_actor)
    finally:
      torch.set_float32_matmul_precision(precision)
    self.num_updates += count
    with torch.no_grad():
      values = torch.stack(self._metrics).tolist()
    metrics = dict(zip(('critic_loss', 'q', 'target_q', 'actor_loss', 'entropy', 'alpha'), values))
    metrics.update(updates=count, learner_updates=self.num_updates)
    return metrics

  @torch.no_grad()
  def _target(self, next_observation, reward, bootstrap, noise):
    """The TD target y: the reward plus the discounted soft value of the next state."""
    next_action, next_log_prob = self.policy.sample_features(next_observation, noise)
    next_q = self.target_critic(next_observation, next_action).amin(0)
    return reward + bootstrap * (next_q - self.log_alpha.exp() * next_log_prob)

  def _update(self, observation, action, target, noise, update_actor):
    """One gradient step on the critics' loss and, if `update_actor`, the actor's and alpha's.

    All losses come from one backward pass: each touches only its own parameters. So the actor's
    loss reads the critics before this step's update, where Stable-Baselines3 reads them after
    it: one step of lag, which saves a second backward and optimiser call.
    """
    q = self.critic(observation, action)
    loss = critic_loss = 0.5 * (q - target).pow(2).mean(-1).sum()
    if update_actor:
      alpha = self.log_alpha.detach().exp()
      new_action, log_prob = self.policy.sample_features(observation, noise)
      new_q = self.critic(observation, new_action, detach=True).amin(0)  # Not to move the critic.
      actor_loss = (alpha * log_prob - new_q).mean()
      alpha_loss = -(self.log_alpha * (log_prob.detach() + self._target_entropy)).mean()
      loss = loss + actor_loss + alpha_loss
    # Without a gradient (an actor that sat this step out), Adam leaves a parameter alone.
    self.optimizer.zero_grad(set_to_none=True)
    loss.backward()
    self.optimizer.step()
    with torch.no_grad():
      # Polyak averaging, in one call for all the parameters.
      # pylint: disable-next=protected-access
      torch._foreach_lerp_(self._target_params, self._critic_params, self.config.tau)
      # Kept as tensors: reading them out per update would cost more than the update's tail.
      self._metrics[:3] = critic_loss.detach(), q.detach().mean(), target.mean()
      if update_actor:
        self._metrics[3:] = actor_loss.detach(), -log_prob.detach().mean(), alpha

  def _take_in_new_transitions(self):
    """The normaliser sees each new transition once, and each one that arrives once the table
    holds `warmup_steps` earns `utd` updates. A resumed run's new, empty table refills for
    `warmup_steps` before updates start again."""
    new = self._table.num_added - self._seen
    if new > 0:
      self.policy.normalizer.update(self._table.newest(new)['observation'])
      self._seen = self._table.num_added
      ready = len(self._table) - max(self.config.warmup_steps, self.config.batch_size)
      self._credit += self.config.utd * max(0, min(new, ready))

  def get_variables(self, names):
    available = {'policy': self.policy.state_dict, 'critic': self.critic.state_dict}
    return [available[name]() for name in names]

  def save(self):
    return {
        'policy': self.policy.state_dict(), 'critic': self.critic.state_dict(),
        'target_critic': self.target_critic.state_dict(), 'log_alpha': self.log_alpha.detach(),
        'optimizer': self.optimizer.state_dict(),
        'num_updates': self.num_updates, 'seen': self._seen, 'credit': self._credit,
        'generator': _generator_state(self._generator),
        'torch_generator': self._torch_generator.get_state(),
        'network_config': self.network_config.to_dict(), 'config': self.config.to_dict()}

  def restore(self, state):
    saved = networks.NetworkConfig.from_dict(state['network_config'])
    if saved != self.network_config:
      raise ValueError(f'Checkpoint was made for network {saved}, not {self.network_config}.')
    self.policy.load_state_dict(state['policy'])
    self.critic.load_state_dict(state['critic'])
    self.target_critic.load_state_dict(state['target_critic'])
    with torch.no_grad():
      self.log_alpha.copy_(state['log_alpha'])
    self.optimizer.load_state_dict(state['optimizer'])
    self.num_updates = int(state['num_updates'])
    # The replay table is not saved: a new one is taken in from its start.
    self._seen = min(int(state['seen']), self._table.num_added)
    self._credit = float(state['credit'])
    self._generator.bit_generator.state = _generator_from_state(state['generator'])
    self._torch_generator.set_state(state['torch_generator'])


def _generator_state(generator):
  """A numpy generator's state as plain values; its 128-bit integers as strings."""
  state = generator.bit_generator.state
  return {'bit_generator': state['bit_generator'],
          'state': {k: str(v) for k, v in state['state'].items()},
          'has_uint32': int(state['has_uint32']), 'uinteger': int(state['uinteger'])}


def _generator_from_state(saved):
  return dict(saved, state={k: int(v) for k, v in saved['state'].items()})


class SACActor(core.Actor):
  """Samples actions from a `SquashedGaussianPolicy` for batched observations.

  For its first `warmup_steps` transitions it acts uniformly at random in [-1, 1], as SAC's
  exploration warm-up does (give 0 when resuming: the restored policy refills the table). It hands
  every step to `adder` and pulls the policy's weights from `variable_source` in `update`.
  """

  def __init__(self, policy, variable_source=None, adder=None, warmup_steps=0, seed=0,
               deterministic=False):
    self._policy = policy
    self._keys = policy.config.obs_keys
    self._variable_source, self._adder = variable_source, adder
    self._warmup_steps = warmup_steps
    self._deterministic = deterministic
    self._random = np.random.default_rng(seed)
    self.num_steps = 0
    self._policy.eval()

  @torch.no_grad()
  def select_action(self, observation):
    flat = observations.flatten(observation, self._keys)
    if self.num_steps < self._warmup_steps:
      return self._random.uniform(-1, 1, flat.shape[:-1] + (self._policy.config.action_dim,))
    obs = torch.from_numpy(flat)
    if self._deterministic:
      return self._policy(obs).numpy()
    return self._policy.sample(obs)[0].numpy()

  def observe_first(self, timestep):
    if self._adder is not None:
      self._adder.add_first(timestep)

  def observe(self, action, next_timestep):
    # Steps that only reset an environment (they return FIRST) are no transitions.
    self.num_steps += int(np.sum(np.asarray(next_timestep.step_type) != dm_env.StepType.FIRST))
    if self._adder is not None:
      self._adder.add(action, next_timestep)

  def update(self, wait=False):
    if self._variable_source is not None:
      [state] = self._variable_source.get_variables(['policy'])
      self._policy.load_state_dict(state)
