"""Keeps a goal dragged in dm_control's viewer on the floor.

The viewer moves a selected mocap body in a plane facing the camera (Ctrl+right-drag) or in the
horizontal plane (Ctrl+Shift+right-drag), and rotates it (Ctrl+left-drag). It writes the dragged
pose into mjData once per frame, before it steps the environment. A goal is a point on the floor,
so before every step the wrapper below puts the goal back at its starting height and orientation
and keeps only its horizontal position.
"""

import mujoco


def keep_goal_on_floor(env, policy, body='goal'):
  """Returns `policy` wrapped so that, before each step, `body` is back at its first height and
  orientation (only its x and y follow the drag). Without such a mocap body, returns `policy`."""
  model = env.physics.model.ptr
  body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
  mocap = model.body_mocapid[body_id] if body_id >= 0 else -1
  if mocap < 0:
    return policy
  # The model's pose, not the data's: the goal is at its model height whatever an episode does.
  height, orientation = float(model.body_pos[body_id, 2]), model.body_quat[body_id].copy()

  def pinned(time_step):
    data = env.physics.data
    data.mocap_pos[mocap, 2] = height
    data.mocap_quat[mocap] = orientation
    return policy(time_step)

  for name in ('close', 'summary', 'stats'):  # A planner's, so the caller can still reach them.
    if hasattr(policy, name):
      setattr(pinned, name, getattr(policy, name))
  pinned.wrapped = policy
  return pinned

