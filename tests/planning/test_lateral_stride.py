"""StrideScale: integral action on the scale of the hybrid gait's lateral command."""

from __future__ import annotations

import pytest

from rollwalk.planning.planner import StrideScale

T_S = 0.25  # [s]


def _stride_loop(command: float, plant_gain: float, steps: int, gain: float = 0.3) -> StrideScale:
    """Steps of a plant whose mean lateral velocity is ``plant_gain`` × the MPC's reference."""
    stride = StrideScale()
    for _ in range(steps):
        velocity = plant_gain * stride.scale * command
        for _ in range(25):
            stride.add(velocity, T_S / 25)
        stride.step_done(command, gain, 0.5)
    return stride


def test_the_scale_cancels_an_over_tracking_factor():
    stride = _stride_loop(0.15, 1.45, 40)
    assert stride.scale == pytest.approx(1 / 1.45, rel=1e-3)
    assert 1.45 * stride.scale * 0.15 == pytest.approx(0.15, rel=1e-3)
    assert _stride_loop(-0.3, 1.45, 40).scale == pytest.approx(1 / 1.45, rel=1e-3)  # either side


def test_no_command_no_learning_and_the_start_is_not_integrated():
    assert _stride_loop(0.0, 1.45, 40).scale == 1.0  # a zero command stays zero
    assert _stride_loop(0.02, 1.45, 40).scale == 1.0  # below MIN_COMMAND
    assert _stride_loop(0.15, 1.45, StrideScale.SETTLE_STEPS).scale == 1.0
    assert _stride_loop(0.15, 1.45, 40, gain=0.0).scale == 1.0


def test_the_scale_is_bounded_and_resets():
    stride = _stride_loop(0.15, 5.0, 60)  # a plant 5× too fast: the bound holds
    assert stride.scale == pytest.approx(0.5)
    stride.reset()
    assert stride.scale == 1.0
