"""What every part of the agents uses and none owns: counters, loggers, atomic files, checkpoints
(loaded with `weights_only`) and headless video."""
