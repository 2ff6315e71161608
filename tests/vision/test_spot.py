"""The look at the IR spot (mjpatrol.vision.spot): where the spot is in the frame, and
the neutral-shell rule, against the pinhole model and painted frames."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mjpatrol.vision.camera import Intrinsics
from mjpatrol.vision.spot import DEFAULT_SPOT, neutral_share, shows_teammate, spot_pixel

CAM = Intrinsics(208, 160, math.radians(45.2))


@given(
    st.floats(0.05, 1.5),
    st.floats(-0.03, 0.03),
    st.floats(-0.03, 0.03),
)
def test_the_spot_is_where_the_pinhole_model_projects_the_hit_point(rng, right, down):
    # camera frame: x right, y up, looks along -z; the ranger's ray runs parallel to the
    # axis from (right, -down, 0) and meets the surface at depth rng
    x, y = CAM.project(np.array([right, -down, -rng]))
    assert spot_pixel(rng, right, down, CAM) == pytest.approx((x, y), abs=1e-9)


def _frame(rgb: tuple[float, float, float]) -> np.ndarray:
    return np.full((160, 208, 3), np.round(np.array(rgb) * 255), dtype=np.uint8)


SHELL = (0.85, 0.85, 0.88)  # aibo.xml's shell material
POLE = (0.55, 0.50, 0.45)  # the physics course's obstacles


def test_the_shell_shows_a_teammate_and_a_pole_does_not():
    assert shows_teammate(_frame(SHELL), 104, 80) is True
    assert shows_teammate(_frame(POLE), 104, 80) is False
    # the materials' saturations lie either side of the threshold, by a margin
    for rgb, lo, hi in (
        (SHELL, 0, DEFAULT_SPOT.neutral_s - 10),
        (POLE, DEFAULT_SPOT.neutral_s + 10, 255),
    ):
        s = cv2.cvtColor(_frame(rgb)[:1, :1], cv2.COLOR_RGB2HSV)[0, 0, 1]
        assert lo <= s <= hi


def test_the_share_counts_the_window_and_nothing_outside_it():
    f = _frame(POLE)
    f[:, :100] = np.round(np.array(SHELL) * 255)  # shell on the left of column 100
    h = DEFAULT_SPOT.half
    side = 2 * h + 1
    # a window centred on column 100: columns 92..108, of which 92..99 are shell
    assert neutral_share(f, 100.5, 80.5) == pytest.approx(8 / side)
    assert neutral_share(f, 50, 80) == 1.0 and neutral_share(f, 180, 80) == 0.0
    # clipped at the frame's edge; outside it nothing to judge
    assert neutral_share(f, 0, 0) == 1.0
    assert shows_teammate(f, -1, 80) is None and shows_teammate(f, 104, 160) is None
