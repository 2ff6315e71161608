"""What a long physics run shows on stderr (issue 26), so that stdout stays clean for
``--json``: :class:`Progress`, a tqdm bar on a terminal and one line per 10 % otherwise,
from the start when a video is rendered (after :func:`video_cost_note`, one line on what
the frames cost), else only once the run has taken :data:`QUIET_S` of wall time.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from tqdm import tqdm

#: A run without video shows its progress once it has taken this long (wall seconds).
QUIET_S = 10.0
#: CPU time a rendered frame adds on Mesa's CPU rasterizer: "fast" 640 x 360 formation
#: frames ~0.02 s (engines/mujoco/video.py); "nice" area and fence top views measured at
#: 0.17 s (1r5, 4 robots, 60 s: 113 frames, 24.5 s CPU against 5.2 s without video).
FRAME_COST_S = {"fast": 0.02, "nice": 0.15}


def video_cost_note(frames: int, fps: float, quality: str = "nice") -> str:
    """One line: how many frames a ``--video`` renders and about what they cost."""
    cost = frames * FRAME_COST_S.get(quality, FRAME_COST_S["nice"])
    about = f"about {cost:.0f} s" if cost >= 1 else "under 1 s"
    return (
        f"mjpatrol: --video renders {frames} frames at {fps:g} fps, {about} on a CPU "
        "renderer: a video makes a physics run 5-30x slower (--video-fps N renders fewer)"
    )


class Progress:
    """Progress of one run on ``stream`` (stderr), with tqdm's ``update(n)`` / ``n`` /
    ``close()``: a tqdm bar on a terminal, else one line per 10 %. ``video``: shown from
    the start; otherwise only once the run has taken :data:`QUIET_S` of wall time, so
    short runs print nothing. ``total`` and ``n`` count ``unit`` (e.g. simulated s)."""

    def __init__(
        self,
        total: float,
        label: str,
        unit: str = "sim s",
        *,
        video: bool = False,
        stream: TextIO | None = None,
        quiet_s: float = QUIET_S,
        clock=time.perf_counter,
    ) -> None:
        self.total, self.label, self.unit = max(float(total), 1e-9), label, unit
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.quiet_s = 0.0 if video else quiet_s
        self.clock = clock
        self.t0 = clock()
        self.bar = None
        self.next_tenth = 1
        self.n = 0.0

    def update(self, n: float = 1) -> None:
        """``n`` more units done (tqdm's meaning)."""
        self.n = min(self.n + n, self.total)
        elapsed = self.clock() - self.t0
        if elapsed < self.quiet_s:
            return
        if self.tty:
            if self.bar is None:
                self.bar = tqdm(
                    total=round(self.total),
                    desc=self.label,
                    unit=self.unit,
                    file=self.stream,
                    leave=False,
                )
            if int(self.n) > self.bar.n:
                self.bar.update(int(self.n) - self.bar.n)
            return
        tenth = int(10 * self.n / self.total + 1e-9)
        if tenth >= self.next_tenth:
            self.next_tenth = tenth + 1
            left = elapsed * (self.total - self.n) / max(self.n, 1e-9)
            self.stream.write(
                f"mjpatrol: {self.label}: {10 * tenth} % ({self.n:.0f} of "
                f"{self.total:.0f} {self.unit}, {elapsed:.0f} s elapsed, ~{left:.0f} s left)\n"
            )
            self.stream.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
