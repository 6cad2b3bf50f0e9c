"""Shared test configuration. Importing spacerobot_mj sets nothing in the environment (tests/test_packaging.py);
rendering picks its OpenGL context when it renders (MUJOCO_GL, else egl)."""
