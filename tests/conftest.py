import os

# Offscreen rendering works headless through EGL (Mesa's CPU rasterizer here).
os.environ.setdefault("MUJOCO_GL", "egl")
