import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
# No network here: never let a hub lookup wait for one.
os.environ.setdefault("HF_HUB_OFFLINE", "1")
