"""agents.harness.signals: the oscillation metrics of a sampled signal and the trailing gap of a pixel series."""

from __future__ import annotations

import numpy as np

from agents.harness.signals import crossings, overshoot, total_variation, trailing_gap


def test_total_variation_of_a_sine():
    t = np.arange(0.0, 10.0, 0.001)
    a, f = 3.0, 0.5
    assert abs(total_variation(a * np.sin(2 * np.pi * f * t), 10.0) - 4 * a * f) < 1e-3  # 4 a per period
    assert total_variation(np.linspace(0.0, 7.0, 50), 2.0) == 3.5  # a monotone ramp counts once


def test_crossings_and_overshoot():
    t = np.linspace(0, 10, 201)
    assert crossings(3.0 * np.sin(2 * np.pi * 0.5 * t), 2.0) == 9  # 5 periods, 10 half-swings, first sets the side
    assert crossings(1.5 * np.sin(2 * np.pi * 0.5 * t), 2.0) == 0  # inside the hysteresis band
    assert overshoot(np.array([100.0, 20.0, -7.0, -3.0, 1.0])) == 7.0
    assert overshoot(np.array([-50.0, -10.0, -1.0])) == 0.0


def test_trailing_gap_counts_the_frames_out_of_view_at_the_end():
    nan = float("nan")
    gap = trailing_gap([[1.0, nan, nan, nan], [nan, 2.0, 3.0, 4.0], [nan, nan]])
    assert gap.tolist() == [0.75, 0.0, 1.0]
