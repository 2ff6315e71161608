"""Registered scenarios: importing this package registers every scenario a spec may name.

Each module keeps its heavy imports (MuJoCo, planners) inside functions, so loading the
registry stays fast and one broken dependency cannot hide the other scenarios.
"""

from . import (  # noqa: F401  (registers their scenarios)
    area_death,
    ch9,
    fence_table81,
    graph_baselines,
    toy,
)
