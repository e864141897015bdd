"""A batch of locogen environments stepped in one MuJoCo call: `RolloutEnvironment`.

`RolloutEnvironment` is a `vector_env.BatchedEnvironment` (the same stacked time steps, info,
reset after LAST, action checks and errors) whose physics all live in one `mujoco.batch.Batch`:
its thread pool steps every copy in C, and the task's batched methods (`rollout_observation`,
`rollout_reward`, `rollout_command_velocity`, `locogen_ant.rollout_fallen`: the task's one reward,
command and command velocity, called on arrays) turn the batch of
states into observations, rewards, terminations and the info in a few numpy calls. The workers
do the same in Python, one environment at a time, across pipes.

Each environment is still the suite environment that `make_environment(index)` builds, so the
time steps are the suite's on the same seeds and actions (tests/agents/envs/test_rollout_env.py runs both
side by side): its `reset()` starts every episode (the same random draws, start-state pools,
headings and goals), its task keeps the episode's command and draws the joystick's changes in
`after_step`, and its random state is what checkpoints save. Between resets its physics is
stale: `call(function)` loads the batch's state into it first, and saves what `function` changed.

Why `mujoco.batch` and not `mujoco.rollout`: a rollout returns no solver warm start, so each
control step would start from a cold solver, and the states drift from the suite's (measured:
1e-9 after 72 steps, metres by the episode's end). A Batch keeps the warm start in each
simulation's state row, and its steps are bit-identical to `mj_step` on one MjData each.

`unsupported(environment, info)` says why a batch cannot be stepped so (None when it can):
MuJoCo before 3.17 has no `mujoco.batch`; only the locogen_ant Walk, Goto and Joystick tasks
have the batched methods, and only on the flat plane (a terrain is drawn into each
environment's own model, and a batch steps one); and the info must be None or `environments.command_velocity`. Everything
else keeps `BatchedEnvironment`. Joystick pushes are drawn by each environment's task
(`draw_push`) before the batch steps, and added to its velocity row: the suite redoes the
velocity stage after a kick, so both step the kicked state as mj_step does.
"""

import collections
import pickle

import dm_env
import mujoco
import numpy as np
from dm_control.rl import control

from agents.envs import environments
from agents.envs import vector_env
from locogen_suite import locogen_ant
from locogen_suite import terrain

try:  # MuJoCo 3.17 and later.
  from mujoco import batch as mujoco_batch  # pylint: disable=g-import-not-at-top
except ImportError:
  mujoco_batch = None

_TASKS = (locogen_ant.Walk, locogen_ant.Goto, locogen_ant.Joystick)
# The whole state a step continues from, solver warm start included.
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
# The warnings that mean a divergence, which MuJoCo numbers next to each other.
_DIVERGED = slice(int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQACC) + 1)
assert _DIVERGED.stop - _DIVERGED.start == 3
_MAXVAL = 1e10  # mjMAXVAL: a larger position or velocity is bad, and MuJoCo resets the data.


def _command_velocity(task, qpos, qvel, goal, command):
  """`environments.command_velocity` for the batch."""
  along, across = task.rollout_command_velocity(qpos, qvel, goal, command)
  return {'speed': along, 'drift': np.abs(across)}


# Infos the batch computes itself, by the function a BatchedEnvironment would call.
_BATCHED_INFO = {environments.command_velocity: _command_velocity}


def unsupported(environment, info=None):
  """Why `RolloutEnvironment` cannot batch environments like `environment`; None if it can."""
  if mujoco_batch is None:
    return f'MuJoCo {mujoco.__version__} has no mujoco.batch (it came in 3.17)'
  if type(environment) is not control.Environment:  # pylint: disable=unidiomatic-typecheck
    return f'{type(environment).__name__} is not a dm_control control.Environment'
  task, physics = environment.task, environment.physics
  if type(task) not in _TASKS or type(physics) is not locogen_ant.Physics:  # pylint: disable=unidiomatic-typecheck
    return f'{type(task).__name__} is not a locogen_ant task with batched rollout_* methods'
  if task.terrain != terrain.FLAT:
    return ('its ground (locogen_suite.terrain) is drawn into each environment\'s own model, '
            'and a batch steps one model')
  if task.visualize_reward:
    return 'visualize_reward colours the physics at every step'
  spec = environment.observation_spec()
  if not isinstance(spec, collections.abc.Mapping) or list(spec) != list(
      task.rollout_observation(physics.data.qpos, physics.data.qvel, np.zeros(2),
                               np.zeros(2))):
    return 'its observations are not the task\'s (flat_observation?)'
  if info is not None and info not in _BATCHED_INFO:
    return f'the info {getattr(info, "__name__", info)!r} has no batched version'
  return None


def _task_bytes(task):
  """The task's state but for its random stream, as bytes to compare."""
  return pickle.dumps((type(task), {k: v for k, v in vars(task).items() if k != '_random'}))


def _sizes(model):
  return model.nq, model.nv, model.nu, model.nmocap, model.nsensordata


class _RolloutGroup:
  """All the environments, as the one group a `BatchedEnvironment` steps in its process."""

  in_process = True

  def __init__(self, make_environment, num_envs, num_threads, info):
    self.envs = [make_environment(i) for i in range(num_envs)]
    self.num_envs = num_envs
    first = self.envs[0]
    # Environment 0's task scores every state, given each environment's goal or command, so the
    # tasks must be equal but for their random streams; none has started an episode yet.
    same = _task_bytes(first.task)
    sizes = _sizes(first.physics.model)
    for index, env in enumerate(self.envs):
      reason = unsupported(env, info)
      if reason is None and (_task_bytes(env.task) != same or _sizes(env.physics.model) != sizes):
        reason = ('its task or model differs from environment 0\'s; make_environment must build '
                  'the same task, with the same arguments, for every index but its seed')
      if reason is not None:
        raise ValueError(f'RolloutEnvironment cannot step environment {index}: {reason}.')
    self._task = first.task  # Scores every state: each environment's own command is an input.
    self._info = _BATCHED_INFO.get(info)
    model = first.physics.model.ptr
    self._substeps = control.compute_n_steps(first.control_timestep(), first.physics.timestep())
    # What control.Environment ends an episode at (dm_control keeps no public copy).
    self._step_limit = first._step_limit  # pylint: disable=protected-access
    self._batch = mujoco_batch.Batch(model, num_envs, nthread=num_threads)
    self._state = self._batch.state
    self._qpos, self._qvel = self._batch.bind('qpos'), self._batch.bind('qvel')
    self._ctrl = self._batch.bind('ctrl')
    self._low, self._high = np.array(model.actuator_ctrlrange).T
    self._has_goal = first.task.world_command() is None  # Goto: the goal is the command.
    self._goal = np.zeros((num_envs, 2))
    self._command = np.zeros((num_envs, 2))
    # Tasks whose after_step changes the command (the joystick's, walk's turns) are called after
    # each step.
    self._after_step = first.task.changes_command
    # The joystick's kicks, drawn by each task before its step (as its before_step draws them).
    self._pushes = isinstance(first.task, locogen_ant.Joystick)
    self._tasks = [env.task for env in self.envs]
    self._physics = [env.physics for env in self.envs]
    self._steps = np.zeros(num_envs, np.int64)
    self._reset_next = np.ones(num_envs, bool)

  def _load(self, index):
    """Makes environment `index`'s physics state the batch's row, with its goal and command."""
    env = self.envs[index]
    physics = env.physics
    mujoco.mj_getState(physics.model.ptr, physics.data.ptr, self._state[index], _STATE)
    self._batch.warning[index] = 0  # As mj_resetData; a divergence counts from the reset.
    if self._has_goal:
      self._goal[index] = physics.goal_position()
    else:
      self._command[index] = env.task.world_command()

  def _restart(self, index):
    self.envs[index].reset()
    self._load(index)
    self._steps[index] = 0
    self._reset_next[index] = False

  def _timestep(self, step_type, reward, discount, qpos, qvel):
    goal = self._goal if self._has_goal else None
    command = None if self._has_goal else self._command
    observation = self._task.rollout_observation(qpos, qvel, goal, command)
    observation = {k: np.ascontiguousarray(v) for k, v in observation.items()}
    info = {} if self._info is None else self._info(self._task, qpos, qvel, goal, command)
    return dm_env.TimeStep(step_type, reward, discount, observation), info

  def reset(self):
    for index in range(len(self.envs)):
      self._restart(index)
    n = len(self.envs)
    return self._timestep(np.full(n, dm_env.StepType.FIRST, np.int8), np.zeros(n), np.ones(n),
                          self._qpos.copy(), self._qvel.copy())

  def step(self, actions):
    """Steps the environments with checked float64 `actions` [num_envs, nu]; those that ended
    an episode at the last step start a new one instead, as `control.Environment` does."""
    restarting = np.flatnonzero(self._reset_next)
    moving = np.flatnonzero(~self._reset_next)
    # As the task's before_step, which checked the actions already: clipped to the range.
    np.clip(actions, self._low, self._high, out=self._ctrl)
    if self._pushes and self._tasks[0].push_speed:  # Every task is on the same stage.
      for index in moving.tolist():
        kick = self._tasks[index].draw_push()
        if kick is not None:
          self._qvel[index, :2] += kick
    if len(moving):
      self._batch.step(moving if len(restarting) else None, nstep=self._substeps)
    qpos, qvel = self._qpos.copy(), self._qvel.copy()
    # The suite's mj_step1 ends each step: a bad position or velocity resets the data there.
    # (NaN fails `<=` too.)
    good = (np.abs(qpos) <= _MAXVAL).all(1) & (np.abs(qvel) <= _MAXVAL).all(1)
    bad = np.flatnonzero(~good & ~self._reset_next)
    if len(bad):
      self._batch.forward(bad, stage=mujoco.mjtStage.mjSTAGE_VEL)
      qpos[bad], qvel[bad] = self._qpos[bad], self._qvel[bad]
    if self._after_step:
      moved = moving.tolist()
      for index in moved:
        self._tasks[index].after_step(self._physics[index])  # Neither reads the physics.
      if moved:
        self._command[moving] = [self._tasks[index].world_command() for index in moved]
    command = None if self._has_goal else self._command
    reward = self._task.rollout_reward(qpos, qvel, None, self._goal, command)
    diverged = self._batch.warning[:, _DIVERGED, 1].any(1)
    terminated = locogen_ant.rollout_fallen(qpos) | diverged
    self._steps += 1
    timed_out = self._steps >= self._step_limit
    ended = terminated | timed_out
    # A time limit ends the episode with discount 1, even on a step that fell.
    discount = np.where(terminated & ~timed_out, 0.0, 1.0)
    step_type = np.where(ended, dm_env.StepType.LAST, dm_env.StepType.MID).astype(np.int8)
    for index in restarting:
      self._restart(index)
    qpos[restarting], qvel[restarting] = self._qpos[restarting], self._qvel[restarting]
    step_type[restarting] = dm_env.StepType.FIRST
    reward[restarting], discount[restarting] = 0.0, 1.0
    self._reset_next = step_type == dm_env.StepType.LAST
    return self._timestep(step_type, reward, discount, qpos, qvel)

  def call(self, function, arguments=None):
    """`function(env)` on each environment, whose physics holds the batch's state; what it
    changes in the physics (or in a goal or command) is then the batch's too."""
    results = []
    for index, env in enumerate(self.envs):
      physics = env.physics
      mujoco.mj_setState(physics.model.ptr, physics.data.ptr, self._state[index], _STATE)
      mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
      results.append(function(env) if arguments is None else function(env, arguments[index]))
      warnings = self._batch.warning[index].copy()
      self._load(index)
      self._batch.warning[index] = warnings
    return results

  def close(self):
    for env in self.envs:
      env.close()


class RolloutEnvironment(vector_env.BatchedEnvironment):
  """`num_envs` locogen environments made by `make_environment(index)`, stepped together on
  `num_threads` threads (the caller's included) of one `mujoco.batch.Batch`."""

  def __init__(self, make_environment, num_envs, num_threads=1, info=None):
    """Builds the environments.

    Args:
      make_environment: Callable, index -> a locogen_ant environment (`unsupported` says which
        are not), the same task with the same arguments for every index but its seed.
      num_envs: Number of environments.
      num_threads: Threads that step the physics, the caller's included.
      info: None, or `environments.command_velocity`, computed for the batch.

    Raises:
      ValueError: If the environments cannot be batched so (`unsupported`).
    """
    if num_envs < 1:
      raise ValueError(f'num_envs must be at least 1, got {num_envs}.')
    if num_threads < 1:
      raise ValueError(f'num_threads must be at least 1, got {num_threads}.')
    # One group that steps every environment in this process: BatchedEnvironment's checks,
    # errors and batching all run as for any other group.
    group = _RolloutGroup(make_environment, num_envs, num_threads, info)
    first = group.envs[0]
    super().__init__([group], first.observation_spec(), first.action_spec())

  def _step(self, actions):
    # One group: its time step is the batch's, with nothing to slice or stack.
    timestep, self.info = self._groups[0].step(actions)
    return timestep
