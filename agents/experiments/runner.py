"""One training run: the method the registry names, its run directory, and the deterministic
evaluation it ends with (eval.json), the same from run.py and from Python."""

import json
import os

from agents import episode
from agents import policies
from agents import registry
from agents.experiments import phased
from agents.experiments import run_directory
from agents.experiments import training
from agents.experiments.config import check, resolved
from agents.utils import files

EVAL = 'eval.json'  # In the workdir: the final evaluation's metrics.


def final_evaluation(config, policy_path):
  """The evaluation a run ends with; writes its metrics to WORKDIR/eval.json and returns them.

  `eval_episodes` deterministic episodes of the plain task (no `task_kwargs`: no start states,
  no fall cost), seeded with seed + 1000, apart from the training's episodes.
  """
  metrics, _ = episode.evaluate(policies.load_policy(policy_path), config.task,
                                episodes=config.eval_episodes, seed=config.seed + 1000,
                                domain=config.domain)
  files.write_text(os.path.join(config.workdir, EVAL), json.dumps(metrics, indent=2))
  return metrics


def train(config, progress=True):
  """Trains, then evaluates (`final_evaluation`, unless `eval_episodes` is 0); returns the
  path of the saved policy. Resumes from the workdir's checkpoint. With `progress`, it prints the
  policy's path and the evaluation's table."""
  method = registry.method(config.agent)  # Looked up once: the checks and the preset read it.
  check(config, method)
  config = resolved(config, method)  # The one config the run reads from here on.
  with run_directory.RunDirectory(config.workdir, config.resume) as run:
    if hasattr(method, 'builder'):  # A learning method: the shared loop runs its parts.
      policy_path = training.run_builder(config, run, method.builder(config), progress)
    elif hasattr(method, 'Learner'):  # A phased method: the shared procedure runs its phases.
      policy_path = phased.run_phases(config, run, method.Learner, progress)
    else:  # A method with a procedure of its own (steer, which learns nothing).
      policy_path = method.procedure(config, run, progress)
  if progress:
    print(f'policy: {policy_path}')
  if config.eval_episodes:
    metrics = final_evaluation(config, policy_path)
    if progress:
      print(episode.metrics_table(
          metrics, f'evaluation (deterministic, {config.eval_episodes} episodes):'))
  return policy_path
