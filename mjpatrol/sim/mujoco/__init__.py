"""MuJoCo side of mjpatrol: robots, scenes, executor, rendering.

Importing this package sets ``MUJOCO_GL=egl`` when the user has not chosen a backend, so
offscreen rendering works headless (here EGL runs on Mesa's CPU rasterizer).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
