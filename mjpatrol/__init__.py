"""mjpatrol: a MuJoCo physics testbed for multi-robot frequency-based patrolling.

Implements, measures and extends the dissertation "Multi-Robot Frequency-Based
Patrolling": area patrol (Part I), fence patrol (Part II), formations (Part III).
"""

__version__ = "0.1.0"

from . import _speedups

_speedups.install()  # a compiled module older than its source is not run
