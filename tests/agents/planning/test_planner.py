"""agents/planning/planner.py, the sampling-based planner: its rollouts are env.step, its costs
the tasks' rewards (which tests/locogen_suite/test_locogen_ant_rollouts.py checks on one state and on batches).
"""

import itertools

from dm_control import suite
import mujoco
import numpy as np
import pytest

import agents
from agents.planning import planner as planner_lib
import locogen_suite

_FAST = dict(horizon=0.3, num_samples=16, num_knots=3, nthread=2)


def test_rollouts_reproduce_env_step_exactly():
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 3})
  timestep = env.reset()
  for _ in range(3):  # From a mid-episode state, with a warm start of its own.
    timestep = env.step(np.full(8, 0.2))
  planner = planner_lib.Planner(env.physics, env.task, env.control_timestep(),
                                planner_lib.make_config(**_FAST))
  try:
    assert planner.substeps == 5 and planner.steps == 6
    controls = np.random.default_rng(0).uniform(-1, 1, (4, planner.steps, 8))
    controls[1] *= 2  # Beyond the range: the env clips, and so does MuJoCo's ctrlrange.
    states, _ = planner.simulate(env.physics, controls)
    start = env.physics.get_state().copy()
    start_time, warmstart = env.physics.data.time, env.physics.data.qacc_warmstart.copy()
    for sample in range(len(controls)):
      with env.physics.reset_context():
        env.physics.set_state(start)
        env.physics.data.time = start_time
      env.physics.data.qacc_warmstart[:] = warmstart
      for step in range(planner.steps):
        env.step(controls[sample, step])
        data = env.physics.data
        np.testing.assert_array_equal(states[sample, step, 1:16], data.qpos)
        np.testing.assert_array_equal(states[sample, step, 16:30], data.qvel)
        assert states[sample, step, 0] == data.time
  finally:
    planner.close()


def test_interpolation():
  times = np.array([0.0, 3.0, 6.0, 9.0])
  values = np.array([0.5, -1.0, 2.0, 0.0])
  query = np.linspace(-1, 10, 45)
  for kind in planner_lib.INTERPOLATIONS:
    weights = planner_lib.interpolation_matrix(times, query, kind)
    np.testing.assert_allclose(weights.sum(1), 1)  # Constants are kept.
    at_knots = planner_lib.interpolation_matrix(times, times, kind)
    np.testing.assert_allclose(at_knots, np.eye(4), atol=1e-12)
    ends = planner_lib.interpolation_matrix(times, [-5.0, 20.0], kind) @ values
    np.testing.assert_allclose(ends, values[[0, -1]])  # Held beyond the knots.
  zero = planner_lib.interpolation_matrix(times, [0, 2.9, 3, 5, 8.99, 9], 'zero') @ values
  np.testing.assert_allclose(zero, [0.5, 0.5, -1.0, -1.0, 2.0, 0.0])
  linear = planner_lib.interpolation_matrix(times, [1.5, 4, 7.5], 'linear') @ values
  np.testing.assert_allclose(linear, [-0.25, 0.0, 1.0], atol=1e-12)
  # Cubic: lines are exact everywhere, quadratics on the inner segment (central slopes).
  inside = np.linspace(0, 9, 37)
  cubic = planner_lib.interpolation_matrix(times, inside, 'cubic')
  np.testing.assert_allclose(cubic @ (2 * times - 1), 2 * inside - 1, atol=1e-12)
  middle = (inside >= 3) & (inside <= 6)
  np.testing.assert_allclose((cubic @ times**2)[middle], inside[middle]**2, atol=1e-12)
  # ... and the slope is continuous across knots.
  for knot in (3.0, 6.0):
    near = knot + np.array([-2e-6, -1e-6, 1e-6, 2e-6])
    weights = planner_lib.interpolation_matrix(times, near, 'cubic')
    left_a, left_b, right_a, right_b = weights @ values
    np.testing.assert_allclose(left_b - left_a, right_b - right_a, atol=1e-9)


def test_advance_shifts_the_nominal():
  env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 0})
  env.reset()
  planner = planner_lib.Planner(env.physics, env.task, env.control_timestep(),
                                planner_lib.make_config(**dict(_FAST, horizon=0.5, num_knots=4)))
  try:
    knots = np.random.default_rng(0).uniform(-1, 1, (4, 8))
    planner._nominal = knots  # pylint: disable=protected-access
    before = planner.controls(planner.nominal)
    planner.advance(3)
    np.testing.assert_allclose(planner.controls(planner.nominal)[:-3][[0, 3, 6]],
                               before[[3, 6, 9]], atol=1e-12)
  finally:
    planner.close()


@pytest.mark.parametrize('method', planner_lib.METHODS)
def test_planning_improves_on_the_nominal(method):
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 2})
  env.reset()
  planner = planner_lib.Planner(env.physics, env.task, env.control_timestep(),
                                planner_lib.make_config(**dict(_FAST, method=method)))
  try:
    goal = env.physics.goal_position()
    nominal_costs = []
    for _ in range(4):  # Replanning from the same state: the nominal is sample 0 each time.
      planner.plan(env.physics, goal)
      nominal_costs.append(planner.last_costs[0])
    if method == 'sampling':  # It keeps the best sample, so its nominal never gets worse.
      assert all(np.diff(nominal_costs) <= 1e-12)
    assert planner.last_costs.min() <= nominal_costs[0]
    assert nominal_costs[-1] < nominal_costs[0]
  finally:
    planner.close()


def test_proposal_is_one_sample():
  env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 0})
  env.reset()
  seen = []

  def proposal(observation):
    seen.append(observation)
    return np.full(8, 0.7)
  planner = planner_lib.Planner(env.physics, env.task, env.control_timestep(),
                                planner_lib.make_config(**_FAST), proposal=proposal)
  try:
    start = env.physics.get_state().copy()
    planner.plan(env.physics)
    assert len(seen) == planner.steps and set(seen[0]) == set(env.observation_spec())
    np.testing.assert_array_equal(env.physics.get_state(), start)
    np.testing.assert_allclose(planner._controls[1], 0.7)  # pylint: disable=protected-access
  finally:
    planner.close()


def _joint_prior(observations):
  """A stand-in network: a fixed function of the observation, batched."""
  return np.tanh(observations['joint_angles'] - 0.3 * observations['command'][:, :1])


@pytest.mark.parametrize('task', ['walk_pos_y', 'goto'])
def test_prior_cost_scores_the_states_each_control_starts_from(task):
  env = locogen_suite.load('locogen_ant', task, task_kwargs={'random': 3})
  env.reset()
  planner = planner_lib.Planner(env.physics, env.task, env.control_timestep(),
                                planner_lib.make_config(**_FAST, prior_cost=1.0),
                                prior=_joint_prior)
  try:
    rng = np.random.default_rng(0)
    controls = rng.uniform(-1, 1, (2, planner.steps, 8))
    goal = env.physics.goal_position() if task == 'goto' else None
    states, sensordata = planner.simulate(env.physics, controls)
    full = np.repeat(states, planner.substeps, axis=1)  # Only the scored steps are read.
    with_prior = planner.costs(full, np.repeat(sensordata, planner.substeps, axis=1), controls,
                               goal)
    planner.config.prior_cost = 0.0
    without = planner.costs(full, np.repeat(sensordata, planner.substeps, axis=1), controls, goal)
    # The same distance, stepping the environment itself through the first sample's controls.
    expected = 0.0
    copy = locogen_suite.load('locogen_ant', task, task_kwargs={'random': 3})
    timestep = copy.reset()
    for control in controls[0]:
      prior = _joint_prior({k: v[None] for k, v in timestep.observation.items()})[0]
      expected += np.square(control - prior).sum()
      timestep = copy.step(control)
    np.testing.assert_allclose(with_prior[0] - without[0], expected, rtol=1e-9)
  finally:
    planner.close()


def test_prior_cost_pulls_the_plan_towards_the_prior():
  env = locogen_suite.load('locogen_ant', 'walk_pos_x', task_kwargs={'random': 0})
  env.reset()
  target = np.full(8, 0.5)
  gaps = []
  for prior_cost in (0.0, 10.0):
    planner = planner_lib.Planner(
        env.physics, env.task, env.control_timestep(),
        planner_lib.make_config(**dict(_FAST, num_samples=64), prior_cost=prior_cost,
                                iterations=8),
        prior=lambda observations: np.broadcast_to(target, (len(observations['command']), 8)))
    try:
      gaps.append(np.abs(planner.plan(env.physics) - target).mean())
    finally:
      planner.close()
  assert gaps[1] < 0.5 * gaps[0], gaps
  with pytest.raises(ValueError, match='prior'):
    planner_lib.Planner(env.physics, env.task, env.control_timestep(),
                        planner_lib.make_config(prior_cost=1.0))


def test_mpc_policy_plans_without_stepping_the_env():
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 1})
  policy = agents.mpc_policy(env, **_FAST, replan_every=2)
  try:
    timestep = env.reset()
    for _ in range(5):
      physics = env.physics
      spec = mujoco.mjtState.mjSTATE_INTEGRATION
      before = np.empty(mujoco.mj_stateSize(physics.model.ptr, spec))
      mujoco.mj_getState(physics.model.ptr, physics.data.ptr, before, spec)
      xpos = physics.data.xpos.copy()
      action = policy(timestep)
      after = np.empty_like(before)
      mujoco.mj_getState(physics.model.ptr, physics.data.ptr, after, spec)
      np.testing.assert_array_equal(after, before)
      np.testing.assert_array_equal(physics.data.xpos, xpos)
      assert action.shape == (8,) and np.all(np.abs(action) <= 1)
      timestep = env.step(action)
    assert policy.planner.plans == 3  # Every second step.
    assert policy.real_time_factor > 0 and 'real time' in policy.summary()
  finally:
    policy.close()


def test_options():
  options = planner_lib.parse_options('horizon=0.8, num_samples=64,method=cem,preset=precise')
  assert options == {'horizon': 0.8, 'num_samples': 64, 'method': 'cem', 'preset': 'precise'}
  assert planner_lib.parse_options('') == {}
  with pytest.raises(ValueError, match='num_samples'):
    planner_lib.parse_options('samples=3')
  with pytest.raises(ValueError):
    planner_lib.make_config(method='newton')
  assert planner_lib.make_config('responsive', num_samples=8).replan_every == 1


def test_the_planner_refuses_an_environment_that_is_not_a_locogen_task():
  with pytest.raises(ValueError, match=r'locogen task.*rollout_reward.*cartpole\.Balance'):
    agents.mpc_policy(suite.load('cartpole', 'swingup', task_kwargs={'random': 0}))
  with pytest.raises(ValueError, match='dm_control environment'):
    agents.mpc_policy(object())
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 0})
  with agents.mpc_policy(env, num_samples=8, nthread=0) as policy:  # A locogen task still plans.
    assert policy(env.reset()).shape == (8,)


_NO_COSTS = dict(fall_cost=0.0, control_cost=0.0, upright_cost=0.0, distance_cost=0.0,
                 prior_cost=0.0)


def _scored_by_the_env(env, states, goal):
  """Each rollout state's reward, torso upright and distance to `goal`, read off the env's own
  Physics and task (not the batched rollout_* methods the planner uses)."""
  physics = env.physics
  rewards, uprights, distances = np.zeros(states.shape[:2]), np.zeros(states.shape[:2]), \
      np.zeros(states.shape[:2])
  for n in range(states.shape[0]):
    for t in range(states.shape[1]):
      physics.data.qpos[:] = states[n, t, 1:16]
      physics.data.qvel[:] = states[n, t, 16:30]
      mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
      rewards[n, t] = env.task.get_reward(physics)
      uprights[n, t] = physics.torso_upright()
      distances[n, t] = np.linalg.norm(goal - physics.torso_position()[:2])
  return rewards, uprights, distances


def test_each_cost_term_on_its_own_has_its_documented_value_and_sign():
  env = locogen_suite.load('locogen_ant', 'goto', task_kwargs={'random': 5, 'goal': (2.0, 1.0)})
  env.reset()
  config = planner_lib.make_config(**_FAST, **_NO_COSTS)
  planner = planner_lib.Planner(env.physics, env.task, env.control_timestep(), config)
  try:
    controls = np.random.default_rng(1).uniform(-1, 1, (2, planner.steps, 8))
    states, sensordata = planner.simulate(env.physics, controls)
    # Sample 1 falls at its third step: the torso turned upside down from then on.
    fall_at = 2
    states[1, fall_at:, 4:8] = (0.0, 1.0, 0.0, 0.0)
    goal = np.array([2.0, 1.0])
    rewards, uprights, distances = _scored_by_the_env(env, states, goal)
    full = np.repeat(states, planner.substeps, axis=1)  # Only the scored steps are read.
    full_sensors = np.repeat(sensordata, planner.substeps, axis=1)

    def cost(**terms):
      for name, value in dict(_NO_COSTS, **terms).items():
        setattr(planner.config, name, value)
      return planner.costs(full, full_sensors, controls, goal)

    # The return: the step that falls earns its reward, the steps after it none.
    plain = cost()
    np.testing.assert_allclose(plain[0], -rewards[0].sum(), rtol=1e-9)
    np.testing.assert_allclose(plain[1], -rewards[1, :fall_at + 1].sum(), rtol=1e-9)
    # A fall costs fall_cost once; the rollout that stays up pays nothing.
    np.testing.assert_allclose(cost(fall_cost=10.0) - plain, [0.0, 10.0], atol=1e-9)
    # Controls: control_cost times the sum over steps of the mean squared control.
    np.testing.assert_allclose(cost(control_cost=0.5) - plain,
                               0.5 * np.square(controls).mean(2).sum(1), rtol=1e-9)
    # Tilt: upright_cost times the sum of (1 - upright); more tilt, more cost.
    np.testing.assert_allclose(cost(upright_cost=0.5) - plain, 0.5 * (1 - uprights).sum(1),
                               rtol=1e-9)
    assert (cost(upright_cost=0.5) - plain)[1] > (cost(upright_cost=0.5) - plain)[0]
    # Distance to the goal, capped at distance_cap metres a step.
    np.testing.assert_allclose(cost(distance_cost=0.5, distance_cap=0.0) - plain,
                               0.5 * distances.sum(1), rtol=1e-9)
    np.testing.assert_allclose(cost(distance_cost=0.5, distance_cap=1.0) - plain,
                               0.5 * np.minimum(distances, 1.0).sum(1), rtol=1e-9)
    assert distances.min() > 1.0  # So the cap binds.
  finally:
    planner.close()


def _stubbed_planner(monkeypatch, proposal=None, **options):
  """A planner whose rollouts are skipped and whose cost is a known function of the controls:
  1e5 plus the squared distance of each control from 0.3, so every update can be worked out
  by hand."""
  env = locogen_suite.load('locogen_ant', 'walk_pos_x')
  env.reset()
  config = planner_lib.PlannerConfig(**dict(dict(horizon=0.3, num_samples=8, num_knots=3,
                                                 noise=0.5, nthread=0), **options))
  planner = planner_lib.Planner(env.physics, env.task, env.control_timestep(), config,
                                proposal=proposal)
  monkeypatch.setattr(planner, '_rollout', lambda: None)
  monkeypatch.setattr(planner, '_hold', lambda: None)
  # 1e5 on top: MPPI's weights must not underflow where every cost is large.
  monkeypatch.setattr(planner, 'costs', lambda states, sensordata, controls, goal:
                      1e5 + ((controls - 0.3) ** 2).sum(axis=(1, 2)))
  clock = iter(range(1000))
  monkeypatch.setattr(planner_lib.time, 'perf_counter', lambda: float(next(clock)))
  return planner


def _check_samples(planner, nominal, std, proposed=None):
  """The samples of the last iteration: the nominal, a proposal, then clipped noise."""
  knots, controls = planner._knots, planner._controls  # pylint: disable=protected-access
  low, high = planner._low, planner._high  # pylint: disable=protected-access
  np.testing.assert_array_equal(knots[0], nominal)
  first = 1 if proposed is None else 2
  np.testing.assert_allclose(knots[first:], np.clip(
      nominal + std * planner._noise, low, high))  # pylint: disable=protected-access
  expected = np.clip(np.einsum('tk,skn->stn', planner._weights, knots), low, high)  # pylint: disable=protected-access
  if proposed is not None:
    expected[1] = proposed
    np.testing.assert_allclose(knots[1], planner._projection @ proposed)  # pylint: disable=protected-access
  np.testing.assert_allclose(controls, expected)


@pytest.mark.parametrize('interpolation', planner_lib.INTERPOLATIONS)
def test_mppi_moves_the_nominal_to_the_costs_softmax_of_the_samples(monkeypatch, interpolation):
  # Cubic splines overshoot their knots: the controls must be clipped again.
  planner = _stubbed_planner(monkeypatch, method='mppi', temperature=20.0, noise=2.0,
                             interpolation=interpolation)
  for _ in range(2):
    nominal = planner.nominal
    best = planner._iterate(None, None)  # pylint: disable=protected-access
    _check_samples(planner, nominal, 2.0)  # MPPI samples with the fixed noise.
    costs = planner.last_costs
    assert best == int(np.argmin(costs))
    weights = np.exp(-(costs - costs.min()) / 20.0)
    np.testing.assert_allclose(planner.nominal, np.tensordot(
        weights / weights.sum(), planner._knots, axes=1))  # pylint: disable=protected-access
  # One tick of the fake clock for each phase, each iteration: the timings add up.
  assert planner.timings['sampling'] == planner.timings['rollout'] == 2.0
  assert planner.timings['cost'] == 2.0


@pytest.mark.parametrize('elite_fraction, elites', [(0.1, 2), (0.2, 2), (0.4, 3)])
def test_cem_refits_the_mean_and_spread_of_its_elites(monkeypatch, elite_fraction, elites):
  # 8 samples x the fraction, rounded, and never fewer than 2: 0.8 -> 2, 1.6 -> 2, 3.2 -> 3.
  planner = _stubbed_planner(monkeypatch, method='cem', elite_fraction=elite_fraction,
                             min_noise=0.05)
  std = np.full((3, 8), 0.5)
  for _ in range(2):  # The second round samples with the spread the first refitted.
    nominal = planner.nominal
    planner._iterate(None, None)  # pylint: disable=protected-access
    _check_samples(planner, nominal, std)
    best = planner._knots[np.argsort(planner.last_costs)[:elites]]  # pylint: disable=protected-access
    np.testing.assert_allclose(planner.nominal, best.mean(0))
    std = np.maximum(best.std(0), 0.05)
    np.testing.assert_allclose(planner._std, std)  # pylint: disable=protected-access
  assert (std > 0.05).any()  # Not all at the floor: the spread was refitted.


def test_the_sampling_method_keeps_the_best_sample_and_a_proposal_is_sample_1(monkeypatch):
  planner = _stubbed_planner(monkeypatch, proposal=lambda observation: np.zeros(8))
  proposed = np.full((planner.steps, 8), 0.3)  # The cost's optimum: the best sample.
  best = planner._iterate(proposed, None)  # pylint: disable=protected-access
  _check_samples(planner, np.zeros((3, 8)), 0.5, proposed)
  assert best == 1
  np.testing.assert_allclose(planner.nominal, planner._projection @ proposed)  # pylint: disable=protected-access


def _stubbed_policy(monkeypatch, task='goto', **kwargs):
  """An MPCPolicy on a fake clock (perf_counter counts 0, 1, 2, ...) whose planner's plans are
  known: plan n is 3 steps of actions n, n + 0.01, n + 0.02."""
  clock = itertools.count()
  monkeypatch.setattr(planner_lib.time, 'perf_counter', lambda: float(next(clock)))
  env = locogen_suite.load('locogen_ant', task, task_kwargs={'random': 1})
  policy = planner_lib.mpc_policy(env, **dict(_FAST, nthread=0), replan_every=2, **kwargs)
  calls = {'goals': [], 'advanced': [], 'resets': 0}

  def plan(physics, goal=None):
    calls['goals'].append(goal)
    policy.planner.plans += 1
    n = policy.planner.plans
    return np.full((3, 8), float(n)) + np.arange(3)[:, None] * 0.01

  def reset():
    calls['resets'] += 1

  monkeypatch.setattr(policy.planner, 'plan', plan)
  monkeypatch.setattr(policy.planner, 'advance', calls['advanced'].append)
  monkeypatch.setattr(policy.planner, 'reset', reset)
  return env, policy, calls


def test_the_mpc_policy_acts_its_plan_replans_when_it_runs_out_and_counts_its_time(
    monkeypatch, capsys):
  env, policy, calls = _stubbed_policy(monkeypatch, verbose=True, report_every=4.0)
  first = env.reset()
  middle = env.step(np.zeros(8))
  actions = [policy(first)]
  assert policy.stats()['ms_per_plan'] == 1000.0  # One plan, one tick.
  assert policy.summary().endswith(', sampling 0.00')  # No proposal, no prior: no more.
  actions += [policy(middle) for _ in range(3)]
  # replan_every 2 of each 3-step plan: plan 1's first two actions, then plan 2's.
  assert [a[0] for a in actions] == pytest.approx([1.0, 1.01, 2.0, 2.01])
  assert calls['advanced'] == [2] and calls['resets'] == 1
  goal = env.physics.goal_position()
  assert len(calls['goals']) == 2 and all(np.array_equal(g, goal) for g in calls['goals'])
  # Each call spans one tick (start, end) and starts two ticks after the last one did.
  stats = policy.stats()
  assert stats['steps'] == 4 and stats['plans'] == 2
  assert stats['policy_seconds'] == 4.0 and stats['ms_per_plan'] == 2000.0
  assert policy.loop_seconds == 6.0 and policy.loop_real_time_factor == pytest.approx(
      3 * env.control_timestep() / 6.0)
  # verbose: a summary on stderr when report_every (4) seconds have passed: at ends 4 and 8.
  assert capsys.readouterr().err.count('mpc: ') == 2
  policy.planner.timings['proposal'] = 0.5
  assert ', proposal 250.0' in policy.summary() and ', prior' not in policy.summary()
  policy.planner.timings['prior'] = 0.2
  assert policy.summary().endswith(', proposal 250.0, prior 100.0')
  # A new episode forgets the plan, and the call from the last episode's is not a loop step.
  policy(env.reset())
  assert calls['resets'] == 2 and calls['advanced'] == [2] and policy.stats()['plans'] == 3
  assert policy.loop_seconds == 6.0
  capsys.readouterr()
  policy.close()
  assert capsys.readouterr().err == policy.summary() + '\n'


def test_a_task_without_a_goal_plans_without_one(monkeypatch, capsys):
  env, policy, calls = _stubbed_policy(monkeypatch, task='walk_pos_x')
  policy(env.reset())
  assert calls['goals'] == [None]
  policy.close()
  assert capsys.readouterr().err == ''  # Not verbose by default.


def test_mpc_policy_builds_its_planner_from_the_preset_the_options_and_its_networks():
  env = locogen_suite.load('locogen_ant', 'walk_pos_x')
  proposal, prior = (lambda observation: np.zeros(8)), (lambda observations: np.zeros((1, 8)))
  policy = planner_lib.mpc_policy(env, 'responsive', proposal=proposal, prior=prior,
                                  num_samples=8, nthread=0, prior_cost=0.1)
  try:
    assert policy.config.replan_every == 1 and policy.config.num_samples == 8
    assert policy.planner.config is policy.config
    assert policy.planner._proposal is proposal and policy.planner._prior is prior  # pylint: disable=protected-access
    assert policy._report_every == 10.0 and policy._verbose is False  # pylint: disable=protected-access
  finally:
    policy.close()
  policy = planner_lib.MPCPolicy(env, planner_lib.make_config(**_FAST))
  assert policy._report_every == 10.0 and policy._verbose is False  # pylint: disable=protected-access
  policy.close()


def test_advance_shifts_cems_spread_with_the_nominal(monkeypatch):
  planner = _stubbed_planner(monkeypatch, method='cem', num_knots=3)
  spread = np.random.default_rng(0).uniform(0.1, 0.9, (3, 8))
  planner._std = spread.copy()  # pylint: disable=protected-access
  planner.advance(1)
  shift = planner_lib.interpolation_matrix(planner._knot_times, planner._knot_times + 1,  # pylint: disable=protected-access
                                           'linear')
  np.testing.assert_allclose(planner._std, shift @ spread)  # pylint: disable=protected-access


def test_controls_are_clipped_to_the_range_on_both_sides(monkeypatch):
  planner = _stubbed_planner(monkeypatch)
  controls = planner.controls(np.array([[5.0] * 4 + [-5.0] * 4] * 3))
  np.testing.assert_array_equal(controls[:, :4], np.broadcast_to(planner._high[:4], (planner.steps, 4)))  # pylint: disable=protected-access
  np.testing.assert_array_equal(controls[:, 4:], np.broadcast_to(planner._low[4:], (planner.steps, 4)))  # pylint: disable=protected-access


@pytest.mark.parametrize('method', ['sampling', 'mppi'])
def test_a_winning_proposal_is_played_as_it_was_proposed_by_the_sampling_method(monkeypatch,
                                                                               method):
  planner = _stubbed_planner(monkeypatch, proposal=lambda observation: np.zeros(8),
                             method=method)
  proposed = np.full((planner.steps, 8), 0.3)
  proposed[0] = 0.29  # Off the knots' lines: its projection is not itself.
  monkeypatch.setattr(planner, '_capture', lambda physics: None)
  monkeypatch.setattr(planner, '_propose', lambda physics: proposed)
  plan = planner.plan(None)
  if method == 'sampling':
    np.testing.assert_array_equal(plan, proposed)
  else:  # MPPI's weighted mean is played, as the knots give it.
    np.testing.assert_allclose(plan, planner.controls(planner.nominal))
    assert not np.array_equal(plan, proposed)
