"""The state estimator against synthetic rolling-without-slipping trajectories (no simulator)."""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
import pinocchio as pin
import pytest
from synthetic_motion import (
    REALISTIC_NOISE,
    Noise,
    SensorReadings,
    Trajectory,
    sensor_readings,
    walking_stance,
)

from rollwalk.errors import ConfigError
from rollwalk.estimation import EstimatorConfig, StateEstimator
from rollwalk.robot.model import RobotModel
from rollwalk.robot.state import RobotState


@dataclasses.dataclass
class Errors:
    velocity_rms: float  # [m/s] base linear velocity, world, norm over axes
    velocity_max: float  # [m/s] worst axis, worst tick
    position_final: np.ndarray  # (3,) [m] |p_est - p_true| at the end
    height_max: float  # [m] worst base z error
    com_position_rms: float  # [m]
    com_velocity_rms: float  # [m/s]
    states: list[RobotState]


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt((x**2).sum(axis=1).mean()))


def run_estimator(
    robot: RobotModel,
    traj: Trajectory,
    noise: Noise | None = None,
    config: EstimatorConfig | None = None,
    readings: list[SensorReadings] | None = None,
    contact: tuple[bool, bool] | None = None,
) -> tuple[StateEstimator, Errors]:
    est = StateEstimator(robot, config)
    est.reset(traj.q[0], traj.v[0])
    readings = sensor_readings(traj, noise) if readings is None else readings
    stance = traj.stance[1:] if contact is None else [contact] * len(readings)
    states = [est.update(s, (bool(c[0]), bool(c[1])), traj.dt) for s, c in zip(readings, stance, strict=True)]
    vel = np.array([s.base_linear_velocity_world for s in states])
    pos = np.array([s.base_position_world for s in states])
    com = np.array([s.com_position_world for s in states])
    vcom = np.array([s.com_velocity_world for s in states])
    ev = vel - traj.base_velocity_world[1:]
    ep = pos - traj.q[1:, 0:3]
    return est, Errors(
        velocity_rms=_rms(ev),
        velocity_max=float(np.abs(ev).max()),
        position_final=np.abs(ep[-1]),
        height_max=float(np.abs(ep[:, 2]).max()),
        com_position_rms=_rms(com - traj.com_position_world[1:]),
        com_velocity_rms=_rms(vcom - traj.com_velocity_world[1:]),
        states=states,
    )


# ---------------------------------------------------------------------- the synthetic data itself
@pytest.mark.parametrize(
    "name", ["rolling_trajectory", "turning_trajectory", "swing_trajectory", "walking_trajectory"]
)
def test_synthetic_trajectories_roll_without_slipping(name: str, request: pytest.FixtureRequest) -> None:
    traj: Trajectory = request.getfixturevalue(name)
    assert traj.constraint_residual < 1e-9  # J_C v = 0 at every tick for every stance wheel
    touchdown_height = traj.contact_height.copy()  # a wheel stays where it touched down
    for k in range(1, len(traj)):
        for i in (0, 1):
            if traj.stance[k, i] and traj.stance[k - 1, i]:
                touchdown_height[k, i] = touchdown_height[k - 1, i]
    drift = np.abs(traj.contact_height - touchdown_height)[traj.stance]
    assert drift.max() < 1e-3  # stance wheels stay on the ground
    assert np.abs(traj.base_velocity_world).max() > 0.1  # it moved


def test_backends_use_the_robot_layer_readings() -> None:
    backend = pytest.importorskip("rollwalk.sim.backend")
    assert backend.SensorReadings is SensorReadings  # one type, defined below both sides


# ---------------------------------------------------------------------- tracking
def test_reset_reproduces_the_initial_state(robot: RobotModel, rolling_trajectory: Trajectory) -> None:
    est = StateEstimator(robot)
    q0, v0 = rolling_trajectory.q[0], rolling_trajectory.v[0]
    state = est.reset(q0, v0)
    np.testing.assert_allclose(state.q, q0, atol=1e-12)
    np.testing.assert_allclose(state.v, v0, atol=1e-12)
    np.testing.assert_allclose(state.com_position_world, rolling_trajectory.com_position_world[0], atol=1e-12)
    np.testing.assert_allclose(state.com_velocity_world, rolling_trajectory.com_velocity_world[0], atol=1e-12)
    np.testing.assert_allclose(est.contact_height, [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(
        state.wheel_centre_position_world, robot.wheel_centre_positions_world(q0), atol=1e-12
    )


@pytest.mark.parametrize("name", ["rolling_trajectory", "turning_trajectory", "walking_trajectory"])
def test_noise_free_tracking(robot: RobotModel, name: str, request: pytest.FixtureRequest) -> None:
    """Perfect sensors: the kinematic velocity is exact, so is the filter (to integration error)."""
    traj: Trajectory = request.getfixturevalue(name)
    _, err = run_estimator(robot, traj)
    assert err.velocity_rms < 1e-4  # measured 8e-6 (the synthetic contact height drifts 0.2 mm)
    assert err.com_velocity_rms < 1e-4
    assert err.position_final.max() < 2e-3  # measured 5e-4 (x/y odometry over 2-2.5 s)
    assert err.height_max < 1e-3
    assert err.com_position_rms < 2e-3
    last, truth_q, truth_v = err.states[-1], traj.q[-1], traj.v[-1]
    np.testing.assert_allclose(last.v, truth_v, atol=1e-4)  # base twist in the base frame, joints
    np.testing.assert_allclose(last.q[3:], truth_q[3:], atol=1e-5)  # orientation (1e-6 rad off) and joints


@pytest.mark.parametrize("name", ["swing_trajectory", "walking_trajectory", "turning_trajectory"])
def test_centroidal_angular_momentum_matches_pinocchio_on_the_true_state(
    robot: RobotModel, name: str, request: pytest.FixtureRequest
) -> None:
    """k_G from the estimator's base-relative kinematics against Pinocchio's
    ``computeCentroidalMomentum`` on the true (q, v): k_G does not depend on the base position or
    on a common linear velocity, so only the orientation and twist errors remain."""
    traj: Trajectory = request.getfixturevalue(name)
    _, err = run_estimator(robot, traj)
    model, data = robot.pin_model, robot.pin_model.createData()
    truth = np.array(
        [
            pin.computeCentroidalMomentum(model, data, q, v).angular
            for q, v in zip(traj.q[1:], traj.v[1:], strict=True)
        ]
    )
    estimated = np.array([s.centroidal_angular_momentum_world for s in err.states])
    assert np.abs(truth).max() > 0.1  # the swinging legs carry momentum [kg m²/s]
    np.testing.assert_allclose(estimated, truth, atol=1e-4 * np.abs(truth).max() + 1e-9)


@pytest.mark.parametrize(
    "name", ["rolling_trajectory", "turning_trajectory", "swing_trajectory", "walking_trajectory"]
)
def test_realistic_noise(robot: RobotModel, name: str, request: pytest.FixtureRequest) -> None:
    """gyro 0.01 rad/s, accel 0.1 m/s², orientation 5 mrad, encoders 1e-3 rad and 0.05 rad/s."""
    traj: Trajectory = request.getfixturevalue(name)
    _, err = run_estimator(robot, traj, REALISTIC_NOISE)
    assert err.velocity_rms < 0.04  # measured 0.015-0.017
    assert err.velocity_max < 0.1  # measured ~0.04
    assert err.com_velocity_rms < 0.04  # measured 0.015-0.019 (raw joint-velocity noise)
    assert err.com_position_rms < 0.01  # measured 1-2 mm
    assert err.height_max < 0.005
    for s in err.states:
        assert np.all(np.isfinite(s.q)) and np.all(np.isfinite(s.v))


def test_swinging_leg_uses_the_stance_wheel(robot: RobotModel, swing_trajectory: Trajectory) -> None:
    """One wheel in the air, its leg swinging and the wheel spinning: the stance wheel alone
    gives the base velocity; treating the swing wheel as a contact would be badly wrong."""
    _, err = run_estimator(robot, swing_trajectory)
    assert err.velocity_rms < 1e-4
    assert err.height_max < 1e-3
    # the swing wheel is not a contact: the gate rejects it and the estimate stays correct
    est, err_wrong = run_estimator(robot, swing_trajectory, contact=(True, True))
    assert est.num_rejected_measurements > 0
    assert err_wrong.velocity_rms < 0.05


def test_wrong_contact_without_outlier_handling_is_wrong(
    robot: RobotModel, swing_trajectory: Trajectory
) -> None:
    """The gate and the robust weights are what make the previous test pass (it can fail)."""
    config = EstimatorConfig(velocity_gate_sigma=math.inf, velocity_robust_sigma=math.inf)
    _, err = run_estimator(robot, swing_trajectory, config=config, contact=(True, True))
    assert err.velocity_rms > 0.1
    # robust weights alone (no gate) already limit the damage
    config = EstimatorConfig(velocity_gate_sigma=math.inf)
    _, err_robust = run_estimator(robot, swing_trajectory, config=config, contact=(True, True))
    assert err_robust.velocity_rms < 0.5 * err.velocity_rms


def test_flat_ground_height_reference(robot: RobotModel, rolling_trajectory: Trajectory) -> None:
    _, err = run_estimator(robot, rolling_trajectory, config=EstimatorConfig(height_reference="flat"))
    assert err.height_max < 1e-3


def test_touchdown_holds_the_estimated_contact_height(
    robot: RobotModel, rolling_trajectory: Trajectory
) -> None:
    """A wheel that touches down at a height (a step) keeps that height as its reference."""
    est = StateEstimator(robot)
    est.reset(rolling_trajectory.q[0], rolling_trajectory.v[0])
    readings = sensor_readings(rolling_trajectory)
    for s in readings[:100]:
        est.update(s, (True, False), 0.001)
    est._p[2] += 0.05  # the base height estimate is off by 5 cm when the right wheel lands
    est.update(readings[100], (True, True), 0.001)
    assert est.contact_height[1] == pytest.approx(0.05, abs=0.01)
    assert est.contact_height[0] == pytest.approx(0.0, abs=1e-9)


def test_touchdown_settle_undoes_an_early_scheduled_touchdown(
    robot: RobotModel, walking_trajectory: Trajectory
) -> None:
    """The gait schedules touchdowns; told 30 ms early, the estimator latches each landing wheel
    while it is still descending, and the held heights ratchet the base height up step by step.
    With ``touchdown_settle_s`` the held height follows the wheel down to the ground."""
    readings = sensor_readings(walking_trajectory)
    scheduled = walking_stance(0.35, 0.1)  # the trajectory's own phases (conftest)

    def final_height_error(settle_s: float) -> float:
        est = StateEstimator(robot, EstimatorConfig(touchdown_settle_s=settle_s))
        est.reset(walking_trajectory.q[0], walking_trajectory.v[0])
        for k, reading in enumerate(readings):
            state = est.update(
                reading, scheduled((k + 1) * walking_trajectory.dt + 0.03), walking_trajectory.dt
            )
        return abs(state.base_position_world[2] - walking_trajectory.q[-1, 2])

    held, settled = final_height_error(0.0), final_height_error(0.06)
    assert held > 0.015  # four early touchdowns: ≈ 2 cm too high
    assert settled < 0.35 * held


def test_orientation_complementary_filter_reduces_imu_noise(
    robot: RobotModel, turning_trajectory: Trajectory
) -> None:
    noise = Noise(orientation=0.01, gyro=0.01, seed=3)

    def orientation_rms(weight: float) -> float:
        config = EstimatorConfig(orientation_imu_weight=weight)
        _, err = run_estimator(robot, turning_trajectory, noise, config)
        angles = [
            np.linalg.norm(pin.log3(pin.Quaternion(s.q[3:7]).toRotationMatrix().T
                                    @ pin.Quaternion(q[3:7]).toRotationMatrix()))
            for s, q in zip(err.states, turning_trajectory.q[1:], strict=True)
        ]  # fmt: skip
        return float(np.sqrt(np.mean(np.square(angles))))

    imu_only, blended = orientation_rms(1.0), orientation_rms(0.1)
    assert imu_only == pytest.approx(0.01 * math.sqrt(3), rel=0.2)
    assert blended < 0.4 * imu_only


# ---------------------------------------------------------------------- robustness
def _corrupt(reading: SensorReadings, field: str, index: int | None, value: float) -> SensorReadings:
    out = dataclasses.replace(reading)
    arr = getattr(reading, field)
    if isinstance(arr, np.ndarray):
        arr = arr.copy()
        if index is None:
            arr[:] = value
        else:
            arr[index] = value
    else:
        arr = value
    setattr(out, field, arr)
    return out


def test_non_finite_readings_never_reach_the_state(
    robot: RobotModel, rolling_trajectory: Trajectory, caplog: pytest.LogCaptureFixture
) -> None:
    readings = sensor_readings(rolling_trajectory, REALISTIC_NOISE)
    corruptions = [
        ("imu_quaternion_xyzw", None, math.nan),
        ("imu_quaternion_xyzw", None, 0.0),  # zero-norm quaternion
        ("imu_gyro_base", 1, math.inf),
        ("imu_accelerometer_base", 2, math.nan),
        ("joint_position", 3, math.nan),
        ("joint_velocity", 5, -math.inf),
        ("time_s", None, math.nan),
    ]
    rng = np.random.default_rng(7)
    bad_ticks = set()
    for k in rng.choice(np.arange(100, len(readings)), size=200, replace=False):
        field, index, value = corruptions[int(k) % len(corruptions)]
        readings[k] = _corrupt(readings[k], field, index, value)
        bad_ticks.add(int(k))
    for k in range(1500, 1520):  # a burst: everything is NaN for 20 ms
        readings[k] = dataclasses.replace(
            readings[k],
            imu_quaternion_xyzw=np.full(4, math.nan),
            imu_gyro_base=np.full(3, math.nan),
            imu_accelerometer_base=np.full(3, math.nan),
            joint_position=np.full(12, math.nan),
            joint_velocity=np.full(12, math.nan),
        )
        bad_ticks.add(k)
    with caplog.at_level(logging.WARNING, logger="rollwalk.estimation.estimator"):
        est, err = run_estimator(robot, rolling_trajectory, readings=readings)
    assert est.num_invalid_readings == len(bad_ticks)
    assert any("non-finite" in r.message for r in caplog.records)
    for s in err.states:
        for name in ("q", "v", "com_position_world", "com_velocity_world", "base_linear_velocity_world",
                     "base_angular_velocity_world", "wheel_centre_position_world"):  # fmt: skip
            assert np.all(np.isfinite(getattr(s, name))), name
        assert math.isfinite(s.time_s)
    assert err.velocity_rms < 0.06
    assert err.velocity_max < 0.3


def test_bad_dt_is_survived(robot: RobotModel, rolling_trajectory: Trajectory) -> None:
    est = StateEstimator(robot)
    est.reset(rolling_trajectory.q[0], rolling_trajectory.v[0])
    readings = sensor_readings(rolling_trajectory)
    for dt in (math.nan, -1.0, math.inf, 0.0):
        state = est.update(readings[0], (True, True), dt)
        assert np.all(np.isfinite(state.q)) and np.all(np.isfinite(state.v))


def test_returned_state_is_not_overwritten(robot: RobotModel, rolling_trajectory: Trajectory) -> None:
    est = StateEstimator(robot)
    est.reset(rolling_trajectory.q[0], rolling_trajectory.v[0])
    readings = sensor_readings(rolling_trajectory)
    first = est.update(readings[0], (True, True), 0.001)
    snapshot = dataclasses.replace(first, q=first.q.copy(), v=first.v.copy())
    for s in readings[1:50]:
        est.update(s, (True, True), 0.001)
    np.testing.assert_array_equal(first.q, snapshot.q)
    np.testing.assert_array_equal(first.v, snapshot.v)


@pytest.mark.parametrize(
    "overrides",
    [
        {"kinematic_velocity_noise": 0.0},
        {"acceleration_noise_density": -1.0},
        {"contact_height_noise": math.nan},
        {"initial_velocity_std": math.inf},
        {"height_reference": "lidar"},
        {"orientation_imu_weight": 0.0},
        {"orientation_imu_weight": 1.5},
        {"max_rejected_ticks": 0},
        {"ground_height": math.nan},
        {"touchdown_settle_s": -0.01},
        {"touchdown_settle_s": math.inf},
    ],
)
def test_config_validation(overrides: dict) -> None:
    with pytest.raises(ConfigError, match="estimator"):
        EstimatorConfig(**overrides)


def test_overridden_config_is_validated_by_the_estimator(robot: RobotModel) -> None:
    config = EstimatorConfig()
    config.kinematic_velocity_noise = -1.0  # e.g. a `--set estimator.kinematic_velocity_noise=-1`
    with pytest.raises(ConfigError, match="kinematic_velocity_noise"):
        StateEstimator(robot, config)


def test_reset_rejects_bad_q0(robot: RobotModel) -> None:
    est = StateEstimator(robot)
    with pytest.raises(ValueError, match="q0"):
        est.reset(np.full(robot.nq, math.nan))
    with pytest.raises(ValueError, match="q0"):
        est.reset(np.zeros(5))


def test_wrong_joint_vector_shape_is_an_error(robot: RobotModel, rolling_trajectory: Trajectory) -> None:
    est = StateEstimator(robot)
    reading = sensor_readings(rolling_trajectory)[0]
    with pytest.raises(ValueError, match="shape"):
        est.update(dataclasses.replace(reading, joint_position=np.zeros(11)), (True, True), 0.001)


def test_covariance_is_reported_and_bounded(robot: RobotModel, rolling_trajectory: Trajectory) -> None:
    est, _ = run_estimator(robot, rolling_trajectory, REALISTIC_NOISE)
    assert np.all(est.velocity_std_world < 0.05)
    assert est.position_std_world[2] < 0.01  # z is measured; x, y are odometry and grow
    assert np.all(est.position_std_world[:2] > est.position_std_world[2])


def test_no_wheel_in_contact_predicts_with_the_accelerometer(
    robot: RobotModel, rolling_trajectory: Trajectory
) -> None:
    """A 100 ms gap without any contact (a jump, or a wrong gait flag): prediction only."""
    est = StateEstimator(robot)
    est.reset(rolling_trajectory.q[0], rolling_trajectory.v[0])
    readings = sensor_readings(rolling_trajectory, REALISTIC_NOISE)
    errors = []
    for k, s in enumerate(readings[:1500]):
        contact = (False, False) if 1000 <= k < 1100 else (True, True)
        state = est.update(s, contact, 0.001)
        if 1000 <= k < 1100:
            errors.append(
                np.abs(state.base_linear_velocity_world - rolling_trajectory.base_velocity_world[k + 1])
            )
    assert np.max(errors) < 0.05  # accelerometer noise integrated over 0.1 s, plus the initial error
    assert np.all(est.velocity_std_world > 0)


def test_compiled_rotation_helpers_are_the_python_floats() -> None:
    """The estimator's kernels compile rollwalk.rotations' own functions: the same floats as
    the Python ones (no fast-math), on random quaternions and rates, and below the 1e-12 rad
    threshold where the quaternion is returned as it is."""
    from rollwalk.estimation import kernels
    from rollwalk.rotations import quaternion_after_rotation, rotation_rows_from_quaternion

    rng = np.random.default_rng(3)
    for k in range(200):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        rate = rng.normal(size=3) * (10.0 if k % 2 else 1e-10)
        args = (*quat.tolist(), *rate.tolist(), 1e-3)
        assert kernels._after_rotation(*args) == quaternion_after_rotation(*args)
        assert kernels._rotation_rows(*quat.tolist()) == rotation_rows_from_quaternion(*quat.tolist())


def test_views_of_pin_data_are_the_frame_calls_floats(
    robot: RobotModel, rolling_trajectory: Trajectory
) -> None:
    """The tick reads the wheel joints' placements, the CoM and k_G from views of pin.Data
    (StateEstimator._views_of_data); with those off it asks Pinocchio's frame calls: the same
    states, bitwise, over a noisy rolling trajectory."""
    readings = sensor_readings(rolling_trajectory, REALISTIC_NOISE)
    estimators = [StateEstimator(robot), StateEstimator(robot)]
    assert estimators[0]._views is not None
    estimators[1]._views = None
    for est in estimators:
        est.reset(rolling_trajectory.q[0], rolling_trajectory.v[0])
    for s in readings[:200]:
        a, b = (est.update(s, (True, True), 0.001) for est in estimators)
        for field in dataclasses.fields(a):
            np.testing.assert_array_equal(getattr(a, field.name), getattr(b, field.name), err_msg=field.name)
