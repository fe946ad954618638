"""3-D walking in place: two LIPM footstep MPCs in closed loop with the LIPM."""

import numpy as np
import pytest

from rollwalk.models import LIPM
from rollwalk.planning import WalkingParams, WalkingPlanner3D


def simulate(planner, com_x, com_y, steps=24, replans=3):
    p = planner.params
    lipm = LIPM(p.com_height)
    Ts = p.step_duration
    s, foot = 1, np.array([0.0, 0.11])
    xs, ys, footholds = [], [], []
    for _ in range(steps):
        for k in range(replans):
            tau = k * Ts / replans
            sx = lipm.propagate(com_x[0], com_x[1], foot[0], tau)[:2]
            sy = lipm.propagate(com_y[0], com_y[1], foot[1], tau)[:2]
            plan = planner.solve(np.array(sx), np.array(sy), tuple(foot), Ts - tau, s)
        com_x = np.array(lipm.propagate(com_x[0], com_x[1], foot[0], Ts)[:2])
        com_y = np.array(lipm.propagate(com_y[0], com_y[1], foot[1], Ts)[:2])
        foot, s = np.array([plan.x[0], plan.y[0]]), -s
        xs.append(com_x)
        ys.append(com_y)
        footholds.append(foot)
    return np.array(xs), np.array(ys), np.array(footholds)


@pytest.mark.parametrize("push_x", [0.0, 0.3, -0.3])
def test_walking_in_place_recovers_from_a_sagittal_push(push_x):
    planner = WalkingPlanner3D(WalkingParams())
    y_start = 0.11 - 0.11 / np.cosh(planner.lipm.omega * planner.params.step_duration)
    xs, ys, feet = simulate(planner, np.array([0.0, push_x]), np.array([y_start, 0.0]))
    # stops within a few steps (capture in x), back at rest, alternating lateral steps ≈ d
    assert np.max(np.abs(xs[:, 0])) < 0.5
    np.testing.assert_allclose(xs[-4:, 1], 0.0, atol=0.01)
    steps_y = np.diff(feet[:, 1])
    np.testing.assert_allclose(np.abs(steps_y[-6:]), 0.22, atol=0.01)
    assert np.all(np.abs(np.diff(np.r_[0.0, feet[:, 0]])) <= 0.2 + 1e-9)  # x step bound
    assert abs(ys[-1, 0] - ys[-3, 0]) < 0.01  # no lateral drift in steady state
