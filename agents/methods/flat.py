"""`flat`: PPO from scratch on goto or on drawn headings, the baseline of the generalising methods.

On `walk` the policy learns to walk along a unit heading command; on goto it is run through
`policies.StopAtGoal`, recorded in its file.
"""

from agents.methods import ppo

NAME = 'flat'
HELP = 'PPO from scratch on goto or walk (the baseline)'
TASKS = ('goto', 'walk')
PRESET = ppo.PRESET
# --overlap: the learner updates on one rollout while the actor collects the next.
OVERLAPS = True
# The walk run continued to 9M control steps (more than the selector's budget) is kept too.
# --init_policy starts the run from a policy file's network (training.initialize_policy).
FINE_TUNES = True
CONTROLLERS = {'flat': 'goto_flat.pt', 'flat_walk': 'walk_flat.pt',
               'flat_walk_9M': 'walk_flat_9M.pt'}
builder = ppo.builder
