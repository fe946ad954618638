"""Swing wheel-centre trajectories."""

import numpy as np
import pytest

from rollwalk.planning import Quintic, Side, SwingTrajectory, plan_hybrid_window
from rollwalk.planning.swing import obstacle_margin

R_WHEEL = 0.08


def finite_difference_check(traj, times, x_follow=None):
    h = 1e-6
    for t in times:
        args = () if x_follow is None else (x_follow(t),)
        s = traj.sample(t, *args)
        sp = traj.sample(t + h, *(() if x_follow is None else (x_follow(t + h),)))
        sm = traj.sample(t - h, *(() if x_follow is None else (x_follow(t - h),)))
        np.testing.assert_allclose((sp.position - sm.position) / (2 * h), s.velocity, atol=1e-5)
        np.testing.assert_allclose((sp.velocity - sm.velocity) / (2 * h), s.acceleration, atol=1e-3)


def test_quintic_boundary_conditions():
    q = Quintic(0.7, 1.0, -0.5, 2.0, 3.0, 0.25, -1.0)
    np.testing.assert_allclose(q(0.0), (1.0, -0.5, 2.0), atol=1e-12)
    np.testing.assert_allclose(q(0.7), (3.0, 0.25, -1.0), atol=1e-12)


def test_starts_and_ends_at_points_with_zero_vertical_velocity_and_reaches_lift():
    start, target = np.array([0.0, -0.11, R_WHEEL]), np.array([0.3, -0.25, R_WHEEL])
    traj = SwingTrajectory(start, target, 1.0, 0.3, lift_height=0.1)
    s0, s1 = traj.sample(1.0), traj.sample(1.3)
    np.testing.assert_allclose(s0.position, start, atol=1e-12)
    np.testing.assert_allclose(s1.position, target, atol=1e-12)
    assert s0.velocity[2] == pytest.approx(0.0, abs=1e-12) and s1.velocity[2] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(s1.velocity, 0.0, atol=1e-9)
    zs = [traj.sample(t).position[2] for t in np.linspace(1.0, 1.3, 301)]
    assert max(zs) == pytest.approx(R_WHEEL + 0.1, abs=1e-9)
    assert min(zs) >= R_WHEEL - 1e-12
    finite_difference_check(traj, np.linspace(1.01, 1.29, 15))


def test_retarget_mid_swing_has_no_jumps_and_lands_on_new_target():
    start, target = np.array([0.0, 0.11, R_WHEEL]), np.array([0.0, 0.33, R_WHEEL])
    traj = SwingTrajectory(start, target, 0.0, 0.3, lift_height=0.08)
    before = traj.sample(0.12)
    assert traj.retarget(0.12, np.array([0.05, 0.40, R_WHEEL]))
    after = traj.sample(0.12)
    for a, b in zip(before, after, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
    np.testing.assert_allclose(traj.sample(0.3).position, [0.05, 0.40, R_WHEEL], atol=1e-12)
    np.testing.assert_allclose(traj.sample(0.3).velocity, 0.0, atol=1e-9)
    assert not traj.retarget(0.29, np.array([0.0, 0.5, R_WHEEL]))  # too late: ignored
    finite_difference_check(traj, np.linspace(0.13, 0.29, 9))


def test_follow_x_travels_with_the_robot():
    v = 4.5
    x_follow = lambda t: (0.2 + v * t, v, 0.0)  # noqa: E731
    start = np.array([0.25, -0.11, R_WHEEL])  # 5 cm ahead of the stance wheel at lift-off
    traj = SwingTrajectory(
        start, np.array([0.0, -0.15, R_WHEEL]), 0.0, 0.35, 0.1, follow_x=True, x_follow_start=0.2
    )
    np.testing.assert_allclose(traj.sample(0.0, x_follow(0.0)).position, start, atol=1e-12)
    end = traj.sample(0.35, x_follow(0.35))
    assert end.position[0] == pytest.approx(0.2 + v * 0.35)  # lands beside the stance wheel
    assert end.velocity[0] == pytest.approx(v)
    finite_difference_check(traj, np.linspace(0.01, 0.34, 9), x_follow)


def test_clears_a_box_in_a_planned_hybrid_window():
    """4.5 m/s, 0.5 x 0.08 m box: the wheel's lowest point stays above the box (+1 cm) whenever
    the wheel overlaps it in x."""
    v, Ts, box = 4.5, 0.35, (6.0, 6.5, 0.08)
    margin = 0.3
    w = plan_hybrid_window(0.0, v, box[0], box[1], Side.LEFT, Ts, margin, weight_shift_duration=0.3)
    x_follow = lambda t: (v * t, v, 0.0)  # noqa: E731
    x0 = v * w.swing_start_s
    traj = SwingTrajectory(
        np.array([x0, 0.11, R_WHEEL]),
        np.array([0.0, 0.11, R_WHEEL]),
        w.swing_start_s,
        Ts,
        lift_height=box[2] + 0.04,
        rise_fraction=0.3,
        follow_x=True,
        x_follow_start=x0,
    )
    touched = []
    for t in np.linspace(w.swing_start_s - 0.1, w.swing_end_s + 0.1, 2001):
        p = traj.sample(t, x_follow(t)).position
        overlaps = box[0] - R_WHEEL <= p[0] <= box[1] + R_WHEEL
        if overlaps:
            touched.append(p[2] - R_WHEEL)
    assert touched and min(touched) >= box[2] + 0.01
    up, down = traj.time_above(R_WHEEL + box[2] + 0.01)
    assert v * up <= box[0] - R_WHEEL and v * down >= box[1] + R_WHEEL


def test_bad_arguments():
    with pytest.raises(ValueError):
        SwingTrajectory(np.zeros(3), np.zeros(3), 0.0, 0.0, 0.1)
    with pytest.raises(ValueError):
        SwingTrajectory(np.zeros(3), np.full(3, np.nan), 0.0, 0.3, 0.1)
    with pytest.raises(ValueError):
        SwingTrajectory(np.zeros(3), np.zeros(3), 0.0, 0.3, 0.1, rise_fraction=0.8)


def test_obstacle_margin_and_window_overrides_clear_the_box():
    """The margin helper + per-window swing profile: clear 0.08 m at 4.5 m/s with Ts = 0.35 s."""
    v, Ts, box_h, lift, rise = 4.5, 0.35, 0.08, 0.12, 0.3
    margin = obstacle_margin(v, Ts, lift, rise, box_h, R_WHEEL, clearance=0.01)
    assert margin > R_WHEEL
    w = plan_hybrid_window(0.0, v, 6.0, 6.5, Side.RIGHT, Ts, margin, lift_height=lift, rise_fraction=rise)
    swing = next(p for p in w.phases if p.lift_height is not None)
    assert swing.rise_fraction == rise and swing.start_s == pytest.approx(w.swing_start_s)
    x0 = v * w.swing_start_s
    traj = SwingTrajectory(
        np.array([x0, -0.11, R_WHEEL]),
        np.array([0.0, -0.11, R_WHEEL]),
        w.swing_start_s,
        Ts,
        lift,
        rise_fraction=rise,
        follow_x=True,
        x_follow_start=x0,
    )
    for t in np.linspace(w.swing_start_s, w.swing_end_s, 3001):
        p = traj.sample(t, (v * t, v, 0.0)).position
        if 6.0 - R_WHEEL <= p[0] <= 6.5 + R_WHEEL:
            assert p[2] - R_WHEEL >= box_h + 0.01 - 1e-6
    with pytest.raises(ValueError):
        obstacle_margin(v, Ts, 0.05, rise, box_h, R_WHEEL)
