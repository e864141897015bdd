"""One-off command lines, each run as `python -m agents.tools.NAME` (or `python
agents/tools/NAME.py`); what they make the library reads.

  start_states     records a pool of start states for the walk tasks' `start_states` argument
  command_to_goto  writes a joystick run's policy as a goto controller
"""
