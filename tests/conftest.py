import spacerobot_mj  # noqa: F401  (first: it sets MUJOCO_GL=egl before any test module imports mujoco)
