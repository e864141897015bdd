"""Training runs: `TrainConfig` and `train(config)`, which run.py calls and a Python caller may.

  config         TrainConfig, and the method's recipe and preset resolved into it
  runner         train: the method, its run directory, the final evaluation in eval.json
  training       run_builder: what the learning methods' runs share: environments, the loop,
                 checkpoints
  phased         run_phases: the phased methods' one procedure: restore, progress, logs, a
                 checkpoint and the policy file after each phase, closing
  run_directory  a run's folder: lock, checkpoint, resume checks, logs, overrides
"""

from agents.experiments.config import TrainConfig, check_actors, resolved, with_recipe
from agents.experiments.runner import EVAL, final_evaluation, train
