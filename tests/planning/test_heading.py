"""The heading frame and the reference heading (rollwalk.planning.heading), and the pivot-scrub
observer (rollwalk.wbc.scrub): geometry checked with geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rollwalk.planning.heading import (
    HeadingFrame,
    ReferenceHeading,
    WheelHeadings,
)
from rollwalk.references import ContactPhase, TaskReferences
from rollwalk.robot.state import RobotState
from rollwalk.rotations import wrap_angle, yaw_from_quaternion_xyzw
from rollwalk.wbc.scrub import PivotScrubObserver


def _state(yaw: float = 0.0) -> RobotState:
    quat = np.array([0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)])
    q = np.concatenate([[1.0, 2.0, 0.9], quat])
    return RobotState(
        time_s=0.0,
        q=q,
        v=np.zeros(6),
        com_position_world=np.array([1.0, 2.0, 0.55]),
        com_velocity_world=np.array([0.3, -0.2, 0.0]),
        base_linear_velocity_world=np.zeros(3),
        base_angular_velocity_world=np.zeros(3),
        wheel_centre_position_world=np.array([[0.9, 2.11, 0.08], [1.1, 1.89, 0.08]]),
        wheel_contact=np.array([True, True]),
        centroidal_angular_momentum_world=np.array([0.1, 0.2, 0.3]),
    )


def test_yaw_of_a_quaternion():
    for yaw in (-3.0, -0.4, 0.0, 1.2, 3.1):
        quat = np.array([0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)])
        assert yaw_from_quaternion_xyzw(quat) == pytest.approx(yaw)
    assert wrap_angle(2 * math.pi + 0.1) == pytest.approx(0.1)


def test_the_frame_maps_points_and_vectors_and_back():
    frame = HeadingFrame()
    frame.anchor(0.7, np.array([1.0, 2.0]))
    state = _state()
    local = frame.to_local(state)
    c, s = math.cos(0.7), math.sin(0.7)
    d = state.com_position_world[:2] - (1.0, 2.0)
    np.testing.assert_allclose(local.com_position_world[:2], (c * d[0] + s * d[1], -s * d[0] + c * d[1]))
    assert local.com_position_world[2] == state.com_position_world[2]  # heights untouched
    assert np.linalg.norm(local.com_velocity_world) == pytest.approx(np.linalg.norm(state.com_velocity_world))
    # references planned in the frame come back to the world where the state was
    refs = TaskReferences(
        com_position_world=local.com_position_world.copy(),
        com_velocity_world=local.com_velocity_world.copy(),
        wheel_centre_position_world=local.wheel_centre_position_world.copy(),
    )
    wheels = WheelHeadings(2)
    wheels.double_support(0.7, 0.0)
    frame.to_world(refs, heading_rad=0.7, yaw_rate=0.0, wheels=wheels)
    np.testing.assert_allclose(refs.com_position_world, state.com_position_world, atol=1e-12)
    np.testing.assert_allclose(refs.com_velocity_world, state.com_velocity_world, atol=1e-12)
    np.testing.assert_allclose(
        refs.wheel_centre_position_world, state.wheel_centre_position_world, atol=1e-12
    )
    np.testing.assert_allclose(refs.base_rotation_world[:2, 0], (c, s))
    np.testing.assert_array_equal(refs.wheel_heading_world, [0.7, 0.7])


def test_the_turn_adds_the_rigid_body_terms():
    """A pair of wheels side by side turning in place at ω: ω × r and ω × (ω × r); a CoM moving
    at v turning at ω: the centripetal ω × v."""
    w = 1.5
    refs = TaskReferences(
        com_velocity_world=np.array([2.0, 0.0, 0.0]),
        wheel_centre_position_world=np.array([[0.0, 0.2, 0.08], [0.0, -0.2, 0.08]]),
    )
    wheels = WheelHeadings(2)
    wheels.double_support(0.0, w)
    HeadingFrame().to_world(refs, heading_rad=0.0, yaw_rate=w, wheels=wheels)
    np.testing.assert_allclose(refs.com_acceleration_world, [0.0, 2.0 * w, 0.0])
    np.testing.assert_allclose(refs.wheel_centre_velocity_world[:, :2], [[-w * 0.2, 0.0], [w * 0.2, 0.0]])
    np.testing.assert_allclose(
        refs.wheel_centre_acceleration_world[:, :2], [[0.0, -w * w * 0.2], [0.0, w * w * 0.2]]
    )
    np.testing.assert_array_equal(refs.base_angular_velocity_world, [0.0, 0.0, w])
    np.testing.assert_array_equal(refs.wheel_heading_rate_world, [w, w])


def test_the_reference_yaw_rate_is_slewed():
    heading = ReferenceHeading(max_acceleration=2.0)
    state = _state()
    heading.advance(0.0, 0.0, state)
    rates = [
        heading.advance(0.01 * k, 0.5 if k < 50 else -0.5, state) and heading.yaw_rate for k in range(1, 100)
    ]
    assert rates[0] == pytest.approx(0.02)  # 2 rad/s² × 10 ms
    assert max(rates) == pytest.approx(0.5)
    assert np.all(np.abs(np.diff(rates)) <= 0.02 + 1e-12)
    assert rates[-1] == pytest.approx(-0.5)


def test_in_single_support_the_stance_wheel_keeps_its_heading():
    wheels = WheelHeadings(2)
    wheels.double_support(0.2, 0.5)
    wheels.single_support(0, 0.25, 0.5, lead_s=0.3)  # left stance, 0.3 s: time left + half a step
    np.testing.assert_allclose(wheels.heading, [0.2, 0.25 + 0.5 * 0.3])
    np.testing.assert_allclose(wheels.rate, [0.0, 0.5])


def test_the_reference_heading_integrates_and_does_not_wind_up():
    heading = ReferenceHeading(leash_rad=0.3, max_acceleration=math.inf)
    state = _state(yaw=0.0)
    heading.advance(0.0, 0.5, state)
    assert heading.advance(0.2, 0.5, state) == pytest.approx(0.1)
    # the robot does not follow: the target stays within the leash of the measured yaw
    for k in range(3, 50):
        psi = heading.advance(0.1 * k, 0.5, state)
    assert psi == pytest.approx(0.3)
    # no command: the heading holds
    assert heading.advance(10.0, 0.0, state) == pytest.approx(0.3)


def _refs(rate: float, heading: float = 0.0, phase: ContactPhase = ContactPhase.DS) -> TaskReferences:
    return TaskReferences(
        phase=phase, wheel_heading_world=np.full(2, heading), wheel_heading_rate_world=np.full(2, rate)
    )


def test_the_scrub_observer_learns_from_the_heading_lag():
    observer = PivotScrubObserver(2, tyre_width=0.04, gain=10.0, maximum=1.5)
    lag = 0.1  # the wheels point 0.1 rad behind a left turn (left axle +y, right axle −y)
    axes = np.array([[-math.sin(-lag), math.cos(-lag), 0.0], [math.sin(-lag), -math.cos(-lag), 0.0]])
    assert observer.arms(0.0, _refs(0.0), axes) is None  # not steering: no moment, nothing learnt
    for k in range(1, 101):
        arms = observer.arms(0.01 * k, _refs(0.5), axes)
    np.testing.assert_allclose(observer.coefficient, 10.0 * lag * 1.0, rtol=1e-9)  # ∫ γ δ dt over 1 s
    pivot = 0.5 + observer.align_gain * lag  # the target rate plus the rate that closes the lag
    np.testing.assert_allclose(arms, observer.coefficient * 0.02 * math.tanh(pivot / 0.05))
    # leading a right turn by the same angle (rate < 0, wheels already past): it unlearns
    for k in range(101, 121):
        observer.arms(0.01 * k, _refs(-0.5), axes)
    assert np.all(observer.coefficient < 10.0 * lag * 1.0)
    # single support: no scrub moment (the stance wheel rolls straight)
    assert observer.arms(1.3, _refs(0.5, phase=ContactPhase.LS), axes) is None


def test_a_non_finite_reference_does_not_poison_the_scrub_coefficient():
    observer = PivotScrubObserver(2, tyre_width=0.04, initial=0.5)
    axes = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
    observer.arms(0.0, _refs(0.5), axes)
    observer.arms(0.01, _refs(0.5, heading=math.nan), axes)
    assert np.all(np.isfinite(observer.coefficient))
    assert np.all(np.isfinite(observer.arms(0.02, _refs(0.5), axes)))
