"""A sampling-based planner as a controller: receding-horizon optimisation on `mujoco.rollout`.

Approach 1 of the study (Mordatch et al. 2015) needs a trajectory optimiser as the expert. This is
one that needs no training, in the manner of MJPC's predictive sampling:
  1. The plan is a spline: `num_knots` knots of all 8 controls, spread evenly over `horizon`
     seconds, interpolated ('zero', 'linear' or 'cubic') at every control step.
  2. At every `replan_every` control steps, roll out `num_samples` plans from the environment's
     exact physics state, each control held for the environment's substeps, on a persistent pool
     of `nthread` threads (one MjData each). Sample 0 is the nominal plan itself and, if a
     `proposal` policy is given, sample 1 is that policy's closed-loop rollout; the rest are the
     nominal with Gaussian noise (std `noise`) added to its knots.
  3. Score each rollout with the task's own reward, `task.rollout_reward`, summed over the horizon,
     plus the extra terms below. `method` picks the update: 'sampling' keeps the best sample;
     'mppi' averages the samples weighted by exp(-cost / temperature); 'cem' refits the mean and
     std of the best `elite_fraction`.
  4. Apply the plan's first control(s), shift the nominal forward by the steps taken (holding its
     last knot), and repeat.

cost = -return + fall_cost * fell + control_cost * sum_t mean_u a_tu^2
       + upright_cost * sum_t (1 - upright_t) + distance_cost * sum_t d_t
       + prior_cost * sum_t ||a_t - prior(s_t)||^2
  return:   the task's reward summed over the horizon's control steps. A fall ends it, as it ends
            the episode: the step that falls still earns its reward, later steps do not.
  fell:     1 if the torso's z-axis went below the horizon (or below `fall_upright`), or the
            rollout diverged: the episode would end there, which a short horizon undervalues.
  a_tu:     the controls. A small cost that keeps the planner from chattering at the limits.
  upright:  the z-component of the torso's z-axis. The reward is flat for tilts under 30 degrees,
            and a fall shows in a rollout only once it can no longer be avoided; keeping the
            torso level is what stopped the falls at speed.
  d_t:      goto only, the distance (m) to the goal (at most `distance_cap`, if set). The goto
            reward is flat inside the goal radius, so without it the planner parks at the
            radius' edge.
  prior:    optional, a network policy's action in the state s_t each control starts from
            (Mordatch et al.'s coupling, Algorithm 1's lambda * ||a_pi - a_i||^2): it keeps the
            plans near what the network does, so that the network can learn them. It is
            evaluated on every sample's states at once, through `task.rollout_observation`.

The defaults were chosen by measurement on 2 shared cores (wall times there are noisy):
  - 128 samples, 0.8 s horizon, 6 linear knots, replanning every 2nd step: 102k physics steps per
    simulated second, 20 % fewer than the issue's prototype (0.5 s, 4 knots, every step), and with
    the longer horizon it did not fall after a goal jump (3 of 3 moving-goal episodes) where the
    0.5 s setting fell once in 3.
  - noise 0.6 with upright_cost 0.5: walking along +x at 2.4-3.0 m/s with no falls (3 of 3).
    With the 0.5 s setting: noise 0.3 alone walked at 2.2-2.6 m/s and fell in 2 of 2;
    upright_cost 0.5 stopped the falls (2.2-2.6 m/s, 3 of 3); noise 0.6 on top raised the speed
    to 3.0-3.1 m/s. fall_cost 50 instead of 10 changed nothing (the falls were seen too late),
    nor did a fall_upright of 0.5 stop them.
  - goto: 10 of 10 goals reached and held, no falls, with these defaults (distance_cost 0.1 then;
    see its field for 0.5) and with the prototype's. MPPI needed a temperature of 0.02 (0.1: 1
    of 2 goals); CEM reached 1 of 2.

Rollouts start from mjSTATE_FULLPHYSICS (time, qpos, qvel, act, ...) and the warm start of the
constraint solver; with both, and each control held for the substeps, a rollout reproduces
`env.step` exactly. The full physics state leaves out mocap bodies, so the goal is passed to the
reward separately.
"""

import dataclasses
import math
import sys
import time
import weakref

import mujoco
from mujoco import rollout as mj_rollout
import numpy as np

from locogen_suite import frames
from locogen_suite import locogen_ant

METHODS = ('sampling', 'mppi', 'cem')
INTERPOLATIONS = ('zero', 'linear', 'cubic')
_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
_CONTROL = mujoco.mjtState.mjSTATE_CTRL


@dataclasses.dataclass
class PlannerConfig:
  """The planner's settings. The defaults are the measured ones (see the module docstring)."""
  method: str = 'sampling'  # One of METHODS.
  horizon: float = 0.8  # Seconds planned ahead, rounded to whole control steps.
  num_samples: int = 128  # Rollouts per plan, the nominal (and a proposal) included.
  noise: float = 0.6  # Std of the knot noise, in control units (the range is [-1, 1]).
  num_knots: int = 6  # Spline knots over the horizon; 2 or more.
  interpolation: str = 'linear'  # One of INTERPOLATIONS.
  replan_every: int = 2  # Control steps between plans; the plan runs open-loop in between.
  iterations: int = 1  # Sample-and-update rounds per plan.
  fall_cost: float = 10.0  # Cost of a fall, in reward units (a horizon earns at most ~16).
  # The planner charges `fall_cost` once the torso's upright drops below this, before the
  # environment's fall (below 0), as an earlier warning. 0: the environment's test alone.
  fall_upright: float = 0.0
  control_cost: float = 0.01  # Per control step, times the mean squared control.
  # Goto only: per control step and metre of distance to the goal. Measured: at 0.1 the planner
  # reached 29 of 30 training goals but drifted out of the radius at 3 of them before the end
  # (final 0.52 m); 0.5 held all three within 0.2 m.
  distance_cost: float = 0.5
  # Goto only: the distance term counts at most this many metres (0: no cap), so that it holds
  # the ant at the goal without pulling it faster towards a far one. Measured over compare's
  # rows (30 episodes each): uncapped, 2 of 170 episodes fell and it walked the headings at
  # 3.9 m/s; capped at 1 m, none fell, at 2.7 m/s, and every goal was reached and held.
  distance_cap: float = 1.0
  # Per control step, times 1 - the torso's upright (0 when level). The reward ignores tilts
  # under 30 degrees; this keeps the torso level, which is what avoids falls at speed.
  upright_cost: float = 0.5
  # Per control step, times the squared distance (summed over the controls) between the plan's
  # control and the prior network's action in the same state; 0 without a prior.
  prior_cost: float = 0.0
  temperature: float = 0.02  # MPPI: in cost units; smaller weights the best samples more.
  elite_fraction: float = 0.1  # CEM: the fraction of samples the mean and std are refitted to.
  min_noise: float = 0.3  # CEM: the floor of its adapted std.
  nthread: int = 2  # Rollout threads; 0 or 1 rolls out on the calling thread.
  seed: int = 0  # Seeds the noise.

  def __post_init__(self):
    if self.method not in METHODS:
      raise ValueError(f'method must be one of {METHODS}, got {self.method!r}.')
    if self.interpolation not in INTERPOLATIONS:
      raise ValueError(f'interpolation must be one of {INTERPOLATIONS}, got '
                       f'{self.interpolation!r}.')
    for name in ('num_samples', 'num_knots', 'replan_every', 'iterations'):
      if getattr(self, name) < (2 if name == 'num_knots' else 1):
        raise ValueError(f'{name} is too small: {getattr(self, name)!r}.')
    for name in ('horizon', 'temperature', 'elite_fraction'):
      if not getattr(self, name) > 0:
        raise ValueError(f'{name} must be positive, got {getattr(self, name)!r}.')
    for name in ('noise', 'fall_cost', 'control_cost', 'distance_cost', 'upright_cost',
                 'prior_cost', 'distance_cap', 'min_noise', 'nthread'):
      if getattr(self, name) < 0:
        raise ValueError(f'{name} must be non-negative, got {getattr(self, name)!r}.')


# Named settings; `mpc_policy(env, preset=NAME, **overrides)`. 'default' is PlannerConfig().
PRESETS = {
    'default': {},
    # The prototype setting: replans every step over a shorter horizon; 25 % more
    # rollouts per simulated second, and it sees falls later.
    'responsive': dict(horizon=0.5, num_knots=4, replan_every=1),
    # Twice the samples: better plans at half the speed.
    'precise': dict(num_samples=256),
}


def parse_options(text):
  """Parses 'horizon=0.5,num_samples=128' into a dict typed as PlannerConfig's fields.

  'preset=NAME' is accepted too. An empty string gives {}.
  """
  types = {field.name: field.type for field in dataclasses.fields(PlannerConfig)}
  types['preset'] = 'str'
  options = {}
  for item in filter(None, (part.strip() for part in (text or '').split(','))):
    name, separator, value = item.partition('=')
    name = name.strip()
    if not separator or name not in types:
      raise ValueError(f'Bad planner option {item!r}: expected NAME=VALUE with NAME one of '
                       f'{sorted(types)}.')
    kind = {'int': int, 'float': float, 'str': str}[getattr(types[name], '__name__', types[name])]
    try:
      options[name] = kind(value.strip())
    except ValueError as e:
      raise ValueError(f'Bad value for planner option {name}: {value!r}.') from e
  return options


def make_config(preset=None, **options):
  """Returns the PlannerConfig of `preset` (default 'default') with `options` overriding it."""
  preset = preset or 'default'
  if preset not in PRESETS:
    raise ValueError(f'Unknown planner preset {preset!r}; presets: {sorted(PRESETS)}.')
  names = {field.name for field in dataclasses.fields(PlannerConfig)}
  unknown = sorted(set(options) - names)
  if unknown:
    raise ValueError(f'Unknown planner options {unknown}; options: {sorted(names)}.')
  return PlannerConfig(**{**PRESETS[preset], **options})


def interpolation_matrix(knot_times, query_times, kind):
  """Returns W [Q, K]: `W @ knot_values` is the spline through the knots at `query_times`.

  Every interpolation here is linear in the knot values, so one matrix serves every sample.
  Queries outside the knots hold the nearest end knot.
    zero:   the value of the last knot at or before the query time;
    linear: straight lines between knots;
    cubic:  cubic Hermite segments whose slope at each knot is the secant through its
            neighbours (one-sided at the ends): smooth, through every knot, no global solve.
  """
  knot_times = np.asarray(knot_times, np.float64)
  query = np.clip(np.asarray(query_times, np.float64), knot_times[0], knot_times[-1])
  count = len(knot_times)
  if kind not in INTERPOLATIONS:
    raise ValueError(f'interpolation must be one of {INTERPOLATIONS}, got {kind!r}.')
  if count < 2 or np.any(np.diff(knot_times) <= 0):
    raise ValueError('Need two or more knots at increasing times.')
  segment = np.clip(np.searchsorted(knot_times, query, side='right') - 1, 0, count - 2)
  rows = np.arange(len(query))
  left, right = knot_times[segment], knot_times[segment + 1]
  width = right - left
  u = (query - left) / width
  weights = np.zeros((len(query), count))
  if kind == 'zero':
    weights[rows, segment + (u >= 1)] = 1.0
  elif kind == 'linear':
    weights[rows, segment] = 1 - u
    weights[rows, segment + 1] += u
  else:
    # slopes = D @ values: central differences inside, one-sided at the two ends.
    slopes = np.zeros((count, count))
    for k in range(count):
      before, after = max(k - 1, 0), min(k + 1, count - 1)
      span = knot_times[after] - knot_times[before]
      slopes[k, after] += 1 / span
      slopes[k, before] -= 1 / span
    u2, u3 = u * u, u * u * u
    weights[rows, segment] = 2 * u3 - 3 * u2 + 1
    weights[rows, segment + 1] += -2 * u3 + 3 * u2
    weights += ((u3 - 2 * u2 + u) * width)[:, None] * slopes[segment]
    weights += ((u3 - u2) * width)[:, None] * slopes[segment + 1]
  return weights


def check_task(task):
  """ValueError unless `task` scores batches of rollouts, as locogen's tasks do."""
  if not callable(getattr(task, 'rollout_reward', None)):
    raise ValueError(
        'The planner needs a locogen task, whose rollout_reward scores batches of rollouts; '
        f'{type(task).__module__}.{type(task).__name__} has none. Plan on a locogen_ant task, '
        "such as locogen_suite.load('locogen_ant', 'goto').")


class Planner:
  """Plans the controls of one task's environment; see the module docstring.

  `plan(physics)` returns the chosen plan's controls [steps, nu] for the next `steps` control
  steps, and `advance(n)` shifts the nominal plan once n of them have been applied.
  """

  def __init__(self, physics, task, control_timestep, config=None, proposal=None, prior=None):
    """Builds the planner.

    Args:
      physics: The environment's physics; only its model is kept (the state is read per plan).
      task: The task whose `rollout_reward` is the cost (and whose observations a proposal sees).
      control_timestep: Seconds per environment step: `env.control_timestep()`.
      config: A PlannerConfig.
      proposal: Optional `proposal(observation) -> action`, such as a loaded policy's `actions`.
        Its closed-loop rollout, run on a copy of the physics, is one sample, so a network's
        behaviour is always among the candidates and the planner only ever improves on it.
        It costs one call (and one physics step) per control step of the horizon, per plan.
      prior: Optional `prior(observations) -> actions` over a dict of batched observations
        [M, size] (such as `PolicyFunction.actions`), for the `prior_cost` term. It must need no
        input but the task's observations.
    """
    self.config = config = config or PlannerConfig()
    check_task(task)
    self._task, self._proposal, self._prior = task, proposal, prior
    if config.prior_cost and prior is None:
      raise ValueError('prior_cost needs a prior: the network whose actions the plans stay near.')
    self._model = model = physics.model.ptr
    timestep = model.opt.timestep
    self.substeps = round(control_timestep / timestep)
    if self.substeps < 1 or not math.isclose(self.substeps * timestep, control_timestep):
      raise ValueError(f'The control timestep {control_timestep} is not a whole number of '
                       f'physics timesteps {timestep}.')
    self.control_timestep, self._timestep = control_timestep, timestep
    self.steps = max(1, round(config.horizon / control_timestep))
    if config.num_knots > self.steps:
      raise ValueError(f'num_knots {config.num_knots} exceeds the {self.steps} control steps '
                       f'of a {config.horizon} s horizon.')
    if config.replan_every > self.steps:
      raise ValueError(f'replan_every {config.replan_every} exceeds the horizon\'s {self.steps} '
                       'control steps.')
    self._knot_times = np.linspace(0, self.steps - 1, config.num_knots)
    self._weights = interpolation_matrix(self._knot_times, np.arange(self.steps),
                                         config.interpolation)
    self._projection = np.linalg.pinv(self._weights)  # Controls -> the nearest knots.
    self._low, self._high = model.actuator_ctrlrange.T.copy()
    nu, samples = model.nu, config.num_samples
    self._first_noisy = 1 + (proposal is not None)
    if samples < self._first_noisy:
      raise ValueError('num_samples must leave room for the nominal and the proposal.')

    # Where qpos and qvel sit in a full physics state: after every component of lower bit.
    def component(bit, size):
      start = mujoco.mj_stateSize(model, _STATE & (bit - 1))
      return slice(start, start + size)
    self._qpos = component(mujoco.mjtState.mjSTATE_QPOS, model.nq)
    self._qvel = component(mujoco.mjtState.mjSTATE_QVEL, model.nv)
    nstate, nstep = mujoco.mj_stateSize(model, _STATE), self.steps * self.substeps

    # Buffers for rollout(skip_checks=True), which neither checks, tiles nor allocates.
    self._models = [model] * samples
    self._state = np.empty(nstate)
    self._initial = np.empty((samples, nstate))
    self._warmstart = np.empty((samples, model.nv))
    self._knots = np.empty((samples, config.num_knots, nu))
    self._controls = np.empty((samples, self.steps, nu))
    self._substep_controls = np.empty((samples, nstep, nu))
    self._states = np.empty((samples, nstep, nstate))
    self._sensordata = np.empty((samples, nstep, model.nsensordata))
    self._noise = np.empty((samples - self._first_noisy, config.num_knots, nu))
    # The states at the end of each control step, where the environment scores its reward.
    self._scored = np.arange(self.substeps - 1, nstep, self.substeps)

    threads = config.nthread if config.nthread > 1 else 0
    self._pool = mj_rollout.Rollout(nthread=threads)
    self._datas = [mujoco.MjData(model) for _ in range(max(threads, 1))]
    # Stops the threads when the planner is collected or at exit, whichever comes first.
    self._closer = weakref.finalize(self, self._pool.close)
    self._scratch = physics.copy(share_model=True) if proposal is not None else None
    self._rng = np.random.default_rng(config.seed)
    self.timings = {'rollout': 0.0, 'cost': 0.0, 'sampling': 0.0, 'proposal': 0.0,
                    'prior': 0.0}
    self.plans = 0
    self.last_costs = None
    self.reset()

  def reset(self):
    """Forgets the nominal plan: it restarts from zero controls (and CEM from `noise`)."""
    self._nominal = np.zeros((self.config.num_knots, self._model.nu))
    self._std = np.full_like(self._nominal, self.config.noise)

  def close(self):
    """Stops the rollout threads."""
    self._closer()

  @property
  def nominal(self):
    """The nominal plan's knots [num_knots, nu]."""
    return self._nominal.copy()

  def controls(self, knots):
    """The controls [..., steps, nu] of knots [..., num_knots, nu], clipped to the range."""
    return np.clip(self._weights @ knots, self._low, self._high)

  def advance(self, steps):
    """Shifts the nominal plan (and CEM's std) `steps` control steps ahead."""
    if steps:
      shift = interpolation_matrix(self._knot_times, self._knot_times + steps,
                                   self.config.interpolation)
      self._nominal = shift @ self._nominal
      self._std = shift @ self._std

  def plan(self, physics, goal=None):
    """Returns the controls [steps, nu] to apply from the state of `physics`, which it reads only.

    Args:
      physics: The environment's physics, in the state to plan from.
      goal: The goal (x, y) for tasks with one: mocap bodies are not part of rollout states.
    """
    self._capture(physics)
    proposed = self._propose(physics) if self._proposal is not None else None
    for _ in range(self.config.iterations):
      best = self._iterate(proposed, goal)
    self.plans += 1
    if best == 1 and proposed is not None and self.config.method == 'sampling':
      return proposed.copy()  # What the policy would do, not its projection on the knots.
    return self.controls(self._nominal)

  def improve(self, physics, goal=None, rng=None):
    """The proposal's plan from physics' state, improved by MPPI around it: controls [steps, nu].

    The label of a state for distillation (BMPC's policy-seeded planning). Unlike `plan`, it
    keeps no nominal from call to call: sample 0 is the proposal's own closed-loop rollout, the
    others add smooth noise (std `noise` at the knots, interpolated) to it, and the result is
    their average weighted by exp(-cost / temperature). So the plan is a function of the state,
    the proposal and the noise drawn from `rng` alone, not of the plan in progress, and where no
    sample beats the proposal it stays near the proposal's action.
    `iterations` > 1 samples again around the average.
    """
    if self._proposal is None:
      raise ValueError('improve needs a proposal: the policy whose plan it improves.')
    config = self.config
    rng = self._rng if rng is None else rng
    self._capture(physics)
    mean = self._propose(physics)
    for _ in range(config.iterations):
      start = time.perf_counter()
      noise = rng.standard_normal((config.num_samples - 1, config.num_knots, mean.shape[1]))
      self._controls[0] = mean
      np.add(mean, config.noise * (self._weights @ noise), out=self._controls[1:])
      np.clip(self._controls, self._low, self._high, out=self._controls)
      self._hold()
      middle = time.perf_counter()
      self._rollout()
      end = time.perf_counter()
      costs = self.costs(self._states, self._sensordata, self._controls, goal)
      weights = np.exp(-(costs - costs.min()) / config.temperature)
      mean = np.tensordot(weights / weights.sum(), self._controls, axes=1)
      self.last_costs = costs
      self.timings['sampling'] += middle - start
      self.timings['rollout'] += end - middle
      self.timings['cost'] += time.perf_counter() - end
    self.plans += 1
    return mean

  def _iterate(self, proposed, goal):
    """Samples around the nominal, rolls out, scores and updates it; returns the best sample."""
    config, start = self.config, time.perf_counter()
    knots, controls = self._knots, self._controls
    knots[0] = self._nominal
    self._rng.standard_normal(out=self._noise)
    std = self._std if config.method == 'cem' else config.noise
    np.clip(self._nominal + std * self._noise, self._low, self._high,
            out=knots[self._first_noisy:])
    np.matmul(self._weights, knots, out=controls)
    np.clip(controls, self._low, self._high, out=controls)
    if proposed is not None:
      knots[1] = self._projection @ proposed
      controls[1] = proposed
    self._hold()
    middle = time.perf_counter()
    self._rollout()
    end = time.perf_counter()
    costs = self.costs(self._states, self._sensordata, controls, goal)
    best = int(np.argmin(costs))
    if config.method == 'sampling':
      self._nominal = knots[best].copy()
    elif config.method == 'mppi':
      weights = np.exp(-(costs - costs[best]) / config.temperature)
      self._nominal = np.tensordot(weights / weights.sum(), knots, axes=1)
    else:
      elites = knots[np.argsort(costs)[:max(2, round(config.elite_fraction * len(costs)))]]
      self._nominal = elites.mean(0)
      self._std = np.maximum(elites.std(0), config.min_noise)
    self.last_costs = costs
    done = time.perf_counter()
    self.timings['sampling'] += middle - start
    self.timings['rollout'] += end - middle
    self.timings['cost'] += done - end
    return best

  def _hold(self):
    """Fills the rollout's controls: each control held for the substeps, as `env.step` does."""
    self._substep_controls.reshape(*self._controls.shape[:2], self.substeps, -1)[:] = (
        self._controls[:, :, None, :])

  def _rollout(self):
    """Rolls the held controls out from the captured state into `_states` and `_sensordata`."""
    self._pool.rollout(self._models, self._datas, self._initial, self._substep_controls,
                       control_spec=_CONTROL, skip_checks=True, nstep=self._states.shape[1],
                       initial_warmstart=self._warmstart, state=self._states,
                       sensordata=self._sensordata)

  def _capture(self, physics):
    """Reads the state to plan from (and reads only) `physics`."""
    mujoco.mj_getState(self._model, physics.data.ptr, self._state, _STATE)
    self._initial[:] = self._state
    self._warmstart[:] = physics.data.qacc_warmstart

  def simulate(self, physics, controls):
    """Rolls controls [n <= num_samples, steps, nu] out from physics' state, as `plan` does.

    Returns the full physics states [n, steps, nstate] and sensordata [n, steps, nsensordata]
    at the end of each control step, where `env.step` would return.
    """
    controls = np.asarray(controls, np.float64)
    count = len(controls)
    self._capture(physics)
    self._controls[:count] = controls
    self._controls[count:] = controls[:1]
    self._hold()
    self._rollout()
    return (self._states[:count, self._scored].copy(),
            self._sensordata[:count, self._scored].copy())

  def costs(self, states, sensordata, controls, goal=None):
    """The cost (module docstring) of rollouts: states [N, nstep, nstate] -> costs [N]."""
    config = self.config
    scored = states[:, self._scored]
    qpos, qvel = scored[..., self._qpos], scored[..., self._qvel]
    rewards = self._task.rollout_reward(qpos, qvel, sensordata[:, self._scored], goal)
    # The Ant's fall test, as `Physics.has_fallen`; a rollout that diverged stops its clock, and
    # counts as a fall too.
    expected = self._state[0] + (self._scored + 1) * self._timestep
    fell = (locogen_ant.rollout_fallen(qpos) |
            (np.abs(scored[..., 0] - expected) > self._timestep / 2))
    # The step that falls earns its reward, as in the environment; the steps after it do not.
    counted = np.ones_like(rewards)
    counted[:, 1:] = np.cumprod(~fell[:, :-1], axis=1)
    costs = -(rewards * counted).sum(1)
    upright = frames.rollout_upright(qpos)
    costs += config.fall_cost * (fell | (upright < config.fall_upright)).any(1)
    costs += config.control_cost * np.square(controls).mean(2).sum(1)
    if config.upright_cost:
      costs += config.upright_cost * (1 - upright).sum(1)
    if goal is not None and config.distance_cost:
      distance = np.hypot(goal[0] - qpos[..., 0], goal[1] - qpos[..., 1])
      if config.distance_cap:
        distance = np.minimum(distance, config.distance_cap)
      costs += config.distance_cost * distance.sum(1)
    if config.prior_cost and self._prior is not None:
      costs += config.prior_cost * self._prior_distance(scored, controls, goal)
    return costs

  def _prior_distance(self, scored, controls, goal):
    """sum_t ||a_t - prior(s_t)||^2 per rollout, where s_t is the state control t starts from:
    the captured state for the first, the end of the step before for the rest."""
    start = time.perf_counter()
    count, steps = controls.shape[:2]
    before = np.empty((count, steps, scored.shape[-1]))
    before[:, 0] = self._state
    before[:, 1:] = scored[:, :-1]
    observation = self._task.rollout_observation(before[..., self._qpos], before[..., self._qvel],
                                                 goal)
    flat = {key: value.reshape(count * steps, -1) for key, value in observation.items()}
    actions = np.asarray(self._prior(flat), np.float64).reshape(controls.shape)
    distance = np.square(controls - actions).sum((1, 2))
    self.timings['prior'] += time.perf_counter() - start
    return distance

  def _propose(self, physics):
    """The proposal's closed-loop controls [steps, nu] from physics' state, run on a copy."""
    start = time.perf_counter()
    scratch = self._scratch
    mujoco.mj_copyData(scratch.data.ptr, self._model, physics.data.ptr)
    proposed = np.empty((self.steps, self._model.nu))
    for step in range(self.steps):
      action = np.asarray(self._proposal(self._task.get_observation(scratch)), np.float64)
      proposed[step] = np.clip(action, self._low, self._high)
      scratch.data.ctrl[:] = proposed[step]
      scratch.step(self.substeps)
    self.timings['proposal'] += time.perf_counter() - start
    return proposed


class MPCPolicy:
  """`policy(time_step) -> action`: plans from `env.physics` at every call (or every
  `replan_every`), never stepping it.

  `real_time_factor` is simulated seconds per wall second spent in the policy (planning);
  `loop_real_time_factor` counts the wall time from call to call, so it includes the environment
  step and whatever else the caller does (but not the gaps between episodes). With `verbose`, a
  summary is printed to stderr every `report_every` wall seconds and at `close()`.
  """

  def __init__(self, env, config=None, proposal=None, verbose=False, report_every=10.0,
               prior=None):
    if not all(hasattr(env, name) for name in ('physics', 'task', 'control_timestep')):
      raise ValueError('mpc_policy needs a dm_control environment (its physics, task and '
                       "control_timestep), such as locogen_suite.load('locogen_ant', 'goto'); "
                       f'got a {type(env).__module__}.{type(env).__name__}.')
    self._env = env
    self.config = config or PlannerConfig()
    self.planner = Planner(env.physics, env.task, env.control_timestep(), self.config, proposal,
                           prior)
    self._has_goal = getattr(env.task, 'COMMAND', None) == 'goal'
    self._verbose, self._report_every = verbose, report_every
    self._plan, self._index = None, 0
    self.steps, self.policy_seconds, self.loop_seconds = 0, 0.0, 0.0
    self._loop_steps, self._last_call, self._last_report = 0, None, time.perf_counter()

  def __call__(self, time_step):
    start = time.perf_counter()
    physics = self._env.physics
    if time_step.first() or self._plan is None:
      self.planner.reset()
      self._plan, self._last_call = None, None
    if self._plan is None or self._index >= len(self._plan):
      if self._plan is not None:
        self.planner.advance(self._index)
      goal = physics.goal_position() if self._has_goal else None
      self._plan = self.planner.plan(physics, goal)[:self.config.replan_every]
      self._index = 0
    action = self._plan[self._index].copy()
    self._index += 1
    end = time.perf_counter()
    self.steps += 1
    self.policy_seconds += end - start
    if self._last_call is not None:
      self.loop_seconds += start - self._last_call
      self._loop_steps += 1
    self._last_call = start
    if self._verbose and end - self._last_report >= self._report_every:
      self._last_report = end
      print(self.summary(), file=sys.stderr, flush=True)
    return action

  @property
  def simulated_seconds(self):
    return self.steps * self.planner.control_timestep

  @property
  def real_time_factor(self):
    """Simulated seconds per wall second spent in the policy."""
    return self.simulated_seconds / self.policy_seconds if self.policy_seconds else float('nan')

  @property
  def loop_real_time_factor(self):
    """Simulated seconds per wall second from call to call (policy, env.step and the rest)."""
    if not self.loop_seconds:
      return float('nan')
    return self._loop_steps * self.planner.control_timestep / self.loop_seconds

  def stats(self):
    """The speed figures as a dict (seconds, factors, and the planner's time split)."""
    plans = max(self.planner.plans, 1)
    return {'steps': self.steps, 'plans': self.planner.plans,
            'simulated_seconds': self.simulated_seconds, 'policy_seconds': self.policy_seconds,
            'real_time_factor': self.real_time_factor,
            'loop_real_time_factor': self.loop_real_time_factor,
            'ms_per_plan': 1000 * self.policy_seconds / plans,
            **{f'ms_{name}_per_plan': 1000 * value / plans
               for name, value in self.planner.timings.items()}}

  def summary(self):
    """One line: the real-time factors and where the planning time goes."""
    stats = self.stats()
    return (f'mpc: {stats["simulated_seconds"]:.1f} s simulated, {stats["policy_seconds"]:.1f} s '
            f'planning: {stats["real_time_factor"]:.2f}x real time '
            f'({stats["loop_real_time_factor"]:.2f}x with the env loop); per plan '
            f'{stats["ms_per_plan"]:.1f} ms, of which rollouts {stats["ms_rollout_per_plan"]:.1f}, '
            f'cost {stats["ms_cost_per_plan"]:.2f}, sampling {stats["ms_sampling_per_plan"]:.2f}'
            + (f', proposal {stats["ms_proposal_per_plan"]:.1f}'
               if self.planner.timings['proposal'] else '')
            + (f', prior {stats["ms_prior_per_plan"]:.1f}'
               if self.planner.timings['prior'] else ''))

  def close(self):
    """Prints the summary (when verbose) and stops the rollout threads."""
    if self._verbose and self.steps:
      print(self.summary(), file=sys.stderr, flush=True)
    self.planner.close()

  def __enter__(self):
    return self

  def __exit__(self, *exc_info):
    self.close()


def mpc_policy(env, preset=None, proposal=None, verbose=False, report_every=10.0, prior=None,
               **options):
  """Returns an MPCPolicy for `env`: `policy(time_step) -> action`.

  Args:
    env: A locogen environment; the policy plans from `env.physics` and its task's reward.
    preset: A name in PRESETS; None is 'default'.
    proposal: Optional `proposal(observation) -> action` whose rollout is one sample each plan.
    prior: Optional batched `prior(observations) -> actions` for the `prior_cost` term.
    verbose: Print the real-time factor every `report_every` seconds and at `close()`.
    report_every: Wall seconds between summaries.
    **options: PlannerConfig fields, overriding the preset.
  """
  return MPCPolicy(env, make_config(preset, **options), proposal, verbose, report_every, prior)
