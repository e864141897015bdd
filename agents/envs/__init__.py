"""The environments the agents act in: factories and task facts (`environments`), batches of them
in worker processes (`vector_env`), on Ray actors (`ray_env`) or in one MuJoCo batch
(`rollout_env`), and the observation helpers the policies share (`observations`)."""
