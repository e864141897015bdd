"""Policy files and the policies they load: `load_policy(path) -> policy(time_step) -> action`.

  file_format  writing policy files, references to primitives, `load_policy`
  kinds        the kinds of file it reads, each registered by the module that defines it
  selector, steer, squashed_gaussian
               the kinds beside 'gaussian': each one's policy, `save` and `load`
  fields       checked reading of a file's fields
  building     rebuilding a file's network, its size and shapes checked first
  wrappers     PolicyFunction and the command wrappers (StopAtGoal, GoalVelocity, FixedHeading,
               PreviousAction), and `network_of` a loaded policy
  pretrained   the committed controllers, by name (`resolve`)
  primitives   StackedPrimitives: the four primitives as one batched numpy function
"""

from agents.policies.building import MAX_HIDDEN_LAYERS, MAX_PARAMETERS, build, network_config
from agents.policies.fields import field, is_count, is_dict, is_number
from agents.policies.file_format import (FORMAT, GAUSSIAN, MAX_PRIMITIVES, SLOW_DISTANCE, VERSION,
                                         load_network_policy, load_policy, load_references,
                                         primitive_paths, references, save, save_fixed_heading,
                                         save_goal_velocity, save_network_policy, save_policy,
                                         sha256)
from agents.policies.pretrained import resolve
from agents.policies.wrappers import (FixedHeading, GoalVelocity, PolicyFunction, PREVIOUS_ACTION,
                                      PreviousAction, StopAtGoal, network_of, without_fixed_heading,
                                      wrappers)
# The registry of kinds and the modules that register one each: every kind is known once
# `agents.policies` is imported.
from agents.policies import kinds, selector, squashed_gaussian, steer
