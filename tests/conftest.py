import os

# Offscreen rendering works headless through EGL (Mesa's CPU rasterizer here).
os.environ.setdefault("MUJOCO_GL", "egl")

# Property tests draw the same examples on every run (CI included): a failure found once is
# found again, and a green run is not luck. HYPOTHESIS_PROFILE=explore searches afresh.
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
