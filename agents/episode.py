"""One episode runner, the observers that measure along the way, and the evaluation.

`run_episode(policy, env, observers)` runs `policy(time_step) -> action` in a dm_env environment
from its reset to its last step, as Acme's `EnvironmentLoop.run_episode` does. Each observer
(after Acme's `EnvLoopObserver`) sees the start, every step and the end of the episode, and
contributes metrics: the return, speed and drift along the command, how it ended, the torso's
path and the distance to the goal, recorded physics states, video frames. A caller that wants
another measure passes another observer; the loop stays one.

`evaluate` runs seeded deterministic episodes with the observers that evaluate.py prints and
that every training run ends with (`experiments.train` writes them to eval.json). This module
knows the suite and dm_env only, so methods, compare.py and the command lines all use it.
"""

import contextlib
from typing import Callable, Optional, Sequence

import dm_env
import numpy as np

from agents.utils import video as video_lib
import locogen_suite

Policy = Callable[[dm_env.TimeStep], np.ndarray]


class Observer:
  """Sees one episode at a time; every hook is optional. Observers only read the environment."""

  def episode_start(self, env, timestep: dm_env.TimeStep) -> None:
    """After `env.reset()`."""

  def before_action(self, env, timestep: dm_env.TimeStep) -> None:
    """Before the policy acts on `timestep`, after `before_step` may have changed `env`."""

  def after_step(self, env, timestep: dm_env.TimeStep, action: np.ndarray) -> None:
    """After `env.step(action)` returned `timestep`."""

  def episode_end(self, env, timestep: dm_env.TimeStep) -> dict:
    """After the last step: this observer's metrics of the episode."""
    del env, timestep
    return {}


def run_episode(policy: Policy, env, observers: Sequence[Observer] = (),
                before_step: Optional[Callable[[object, int], None]] = None) -> dict:
  """Runs one episode of `policy` in `env`; returns the observers' metrics, merged in order.

  `before_step(env, step_index)`, when given, runs before every step and may change the
  environment (compare.py's protocols move the goal): the policy then acts on the observation
  of the changed environment.
  """
  timestep = env.reset()
  for observer in observers:
    observer.episode_start(env, timestep)
  steps = 0
  while not timestep.last():
    if before_step is not None:
      before_step(env, steps)
      timestep = timestep._replace(observation=env.task.get_observation(env.physics))
    for observer in observers:
      observer.before_action(env, timestep)
    action = policy(timestep)
    timestep = env.step(action)
    steps += 1
    for observer in observers:
      observer.after_step(env, timestep, action)
  metrics = {}
  for observer in observers:
    metrics.update(observer.episode_end(env, timestep))
  return metrics


class Return(Observer):
  """'return': the sum of the episode's rewards."""

  def episode_start(self, env, timestep):
    self.total = 0.0

  def after_step(self, env, timestep, action):
    self.total += timestep.reward

  def episode_end(self, env, timestep):
    return {'return': self.total}


class CommandVelocity(Observer):
  """'speed' and 'drift': the mean speed along the command and the mean |speed across it| (m/s).

  Along the task's command (`task.command_velocity`: on goto, towards the goal), or along a fixed
  world `direction` (cos, sin). `speeds` holds the speed after every step of the episode.
  """

  def __init__(self, direction=None):
    self._direction = direction

  def episode_start(self, env, timestep):
    self.speeds, self.drifts = [], []

  def after_step(self, env, timestep, action):
    if self._direction is None:
      along, across = env.task.command_velocity(env.physics)
    else:
      along, across = env.physics.velocity_along(*self._direction)
    self.speeds.append(along)
    self.drifts.append(abs(across))

  def episode_end(self, env, timestep):
    return {'speed': float(np.mean(self.speeds)), 'drift': float(np.mean(self.drifts))}


class Ending(Observer):
  """How the episode ended: 'fell' (ended by a fall), 'diverged' (the simulation blew up) and
  'steps'. `terminated` is whether it ended with discount 0, by a fall or a divergence."""

  def episode_start(self, env, timestep):
    self.steps = 0

  def after_step(self, env, timestep, action):
    self.steps += 1

  def episode_end(self, env, timestep):
    diverged = bool(env.physics.diverged())
    self.terminated = bool(timestep.discount == 0)
    return {'fell': self.terminated and not diverged, 'diverged': diverged, 'steps': self.steps}


class Path(Observer):
  """'path': the torso's (x, y) [T + 1, 2], from the first observation to the last."""

  def episode_start(self, env, timestep):
    self.positions = [env.physics.torso_position()[:2]]

  def after_step(self, env, timestep, action):
    self.positions.append(env.physics.torso_position()[:2])

  def episode_end(self, env, timestep):
    return {'path': np.array(self.positions)}


class GoalDistance(Path):
  """On goto: the path, 'distances' [T + 1] from the torso to the goal, and `goal_metrics`."""

  def episode_start(self, env, timestep):
    super().episode_start(env, timestep)
    self.distances = [env.physics.goal_distance()]

  def before_action(self, env, timestep):
    self.distances[-1] = env.physics.goal_distance()  # The goal may have moved.

  def after_step(self, env, timestep, action):
    super().after_step(env, timestep, action)
    self.distances.append(env.physics.goal_distance())

  def episode_end(self, env, timestep):
    metrics = dict(super().episode_end(env, timestep), distances=np.array(self.distances))
    metrics.update(goal_metrics(self.positions, self.distances, env.task.goal_radius,
                                env.control_timestep()))
    return metrics


class States(Observer):
  """'qpos' [T, nq] and 'qvel' [T, nv]: the physics state after every step."""

  def episode_start(self, env, timestep):
    self._qpos, self._qvel = [], []

  def after_step(self, env, timestep, action):
    self._qpos.append(env.physics.data.qpos.copy())
    self._qvel.append(env.physics.data.qvel.copy())

  def episode_end(self, env, timestep):
    model = env.physics.model
    return {'qpos': np.array(self._qpos).reshape(len(self._qpos), model.nq),
            'qvel': np.array(self._qvel).reshape(len(self._qvel), model.nv)}


class Frames(Observer):
  """Hands the physics to `recorder.add` (a `video.Recorder`) at the start and after every step."""

  def __init__(self, recorder):
    self._recorder = recorder

  def episode_start(self, env, timestep):
    self._recorder.add(env.physics)

  def after_step(self, env, timestep, action):
    self._recorder.add(env.physics)


def goal_metrics(positions, goal_distances, goal_radius: float, control_timestep: float) -> dict:
  """Goto metrics of one episode from its torso path and distances to the goal.

  Args:
    positions: [T + 1, 2] torso (x, y), from the first observation to the last.
    goal_distances: [T + 1] torso-to-goal distance at the same times.
    goal_radius: Success radius.
    control_timestep: Seconds per step.

  Returns:
    success (final distance within the radius), final_distance, time_to_reach (seconds to the
    first time within the radius, None if never), path_efficiency (how much closer to the goal
    the ant got, divided by the length of the path it walked, both until it first reached the
    goal or else until the end: 1 for a straight line, 0 for no progress).
  """
  positions, goal_distances = np.asarray(positions), np.asarray(goal_distances)
  reached = np.flatnonzero(goal_distances <= goal_radius)
  end = reached[0] if reached.size else len(positions) - 1
  path_length = float(np.linalg.norm(np.diff(positions[:end + 1], axis=0), axis=1).sum())
  progress = float(goal_distances[0] - goal_distances[end])
  if path_length > 0:
    efficiency = min(1.0, max(0.0, progress / path_length))
  else:  # It did not move: perfect if it started at the goal.
    efficiency = 1.0 if reached.size else 0.0
  return {'success': bool(goal_distances[-1] <= goal_radius),
          'start_distance': float(goal_distances[0]),
          'final_distance': float(goal_distances[-1]),
          'time_to_reach': float(reached[0] * control_timestep) if reached.size else None,
          'path_efficiency': efficiency}


def evaluation_observers(env, recorder=None) -> list:
  """What an evaluation measures in `env`: return, speed, drift, the ending, the path and, on
  goto, the goal metrics; with `recorder`, every frame too."""
  observers = [Return(), CommandVelocity(), Ending(),
               GoalDistance() if hasattr(env.task, 'success') else Path()]
  return observers + ([Frames(recorder)] if recorder is not None else [])


def summarize(results: Sequence[dict]) -> dict:
  """Averages per-episode results (of `evaluation_observers`) into an evaluation's metrics.

  Averaged over episodes: return; speed along the commanded direction (m/s; for goto, towards
  the goal); sideways drift (mean |speed across the command|, m/s); fall rate (episodes ended by
  a fall). For goto also: success rate (final torso-to-goal distance <= the goal radius), mean
  final distance, reach rate and mean time to first reach the goal (over the episodes that
  reached it), and path efficiency (distance to cover / path walked until first reaching it).
  """
  metrics = {'episodes': len(results),
             'mean_return': float(np.mean([r['return'] for r in results])),
             'mean_speed': float(np.mean([r['speed'] for r in results])),
             'slowest_speed': float(np.min([r['speed'] for r in results])),
             'mean_drift': float(np.mean([r['drift'] for r in results])),
             'fall_rate': float(np.mean([r['fell'] for r in results])),
             'divergence_rate': float(np.mean([r['diverged'] for r in results]))}
  if 'success' in results[0]:
    times = [r['time_to_reach'] for r in results if r['time_to_reach'] is not None]
    metrics.update(success_rate=float(np.mean([r['success'] for r in results])),
                   mean_final_distance=float(np.mean([r['final_distance'] for r in results])),
                   reach_rate=len(times) / len(results),
                   mean_time_to_reach=float(np.mean(times)) if times else None,
                   mean_path_efficiency=float(np.mean([r['path_efficiency'] for r in results])))
  return metrics


# Mesa's software renderer (EGL on a CPU) spends half of a frame on the shadow map: without it a
# 640x480 frame renders about twice as fast, and the floor's reflection still shows the gait.
_VIDEO_RENDER_FLAGS = {'shadow': False}


def evaluate(policy: Optional[Policy], task: str, task_kwargs: Optional[dict] = None,
             episodes: int = 20, seed: int = 0, domain: str = 'locogen_ant',
             video: Optional[str] = None, make_policy=None, camera: Optional[str] = None,
             size=(640, 480)):
  """Returns (metrics, per-episode results) of `policy` over `episodes` seeded episodes.

  `make_policy(env) -> policy`, when given, replaces `policy` with one built for the evaluation
  env, as a planner must be; it is closed afterwards, and its `stats()`, if any, join the metrics.
  `video`, a path, records every episode from `camera` (by default 'tracking', and on goto
  'tracking+top': see video.Recorder) at `size` (width, height) pixels.
  """
  env = locogen_suite.load(domain, task, task_kwargs=dict(task_kwargs or {}, random=seed))
  made = None
  try:
    made = make_policy(env) if make_policy is not None else None
    policy = made if made is not None else policy
    recorder = None
    if video:
      width, height = size
      recorder = video_lib.Recorder(
          video, fps=1 / env.control_timestep(), height=height, width=width,
          camera=camera or ('tracking+top' if task == 'goto' else 'tracking'),
          render_flags=_VIDEO_RENDER_FLAGS)
    with recorder or contextlib.nullcontext():
      observers = evaluation_observers(env, recorder)
      results = [run_episode(policy, env, observers) for _ in range(episodes)]
  finally:
    env.close()
    if hasattr(made, 'close'):
      made.close()
  metrics = summarize(results)
  if hasattr(made, 'stats'):
    metrics['policy_stats'] = made.stats()
  return metrics, results


def _text(value):
  """A metric as the table shows it: floats to 3 decimals, None as '-'."""
  if isinstance(value, float):
    return f'{value:.3f}'
  if isinstance(value, dict):
    return ', '.join(f'{key}={_text(item)}' for key, item in value.items()) or '-'
  return '-' if value is None else str(value)


def metrics_table(metrics: dict, title: str) -> str:
  """The metrics as run.py and evaluate.py print them: `title`, then one line per metric."""
  return '\n'.join([title] + [f'  {key:>20}: {_text(value)}' for key, value in metrics.items()])
