"""The sampling-based planner (`planner`), which `agents.mpc_policy` runs: the project's expert,
with no policy file."""
