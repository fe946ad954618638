"""Both simulators, same tests: conventions, sensors, contacts, pushes, and physics sanity.

Physics sanity ("the robot falls with zero torque; it balances with a controller"): the robot is
a wheeled inverted pendulum, so a pure joint PD hold tips over. The hold used here is a stiff
joint PD on the ten leg joints around the nominal posture plus an LQR balance law on the wheels,
designed on the planar wheel + rigid-body pendulum model built from the Pinocchio model, fed by
the IMU (pitch, pitch rate) and the wheel encoders (odometry).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import solve_continuous_are

from rollwalk.robot.model import RobotModel
from rollwalk.sim import make_backend
from rollwalk.sim.backend import SensorNoise, SensorReadings, SimBackend, SimConfig
from rollwalk.sim.terrain import Box, Terrain, perlin_heightfield

SIMS = ("mujoco", "pybullet")
GRAVITY = 9.81  # [m/s^2]
ATOL = 1e-6  # PyBullet returns base orientations to ~1e-7; convention errors are O(1)


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.default()


def pitch_of(quat_xyzw: np.ndarray) -> float:
    """[rad] pitch (rotation about y, nose down positive) of a yaw-pitch-roll orientation."""
    rotation = pin.Quaternion(np.asarray(quat_xyzw)).toRotationMatrix()
    return float(np.arcsin(np.clip(-rotation[2, 0], -1.0, 1.0)))


def tilt_of(quat_xyzw: np.ndarray) -> float:
    """[rad] angle between the base z axis and the world vertical."""
    rotation = pin.Quaternion(np.asarray(quat_xyzw)).toRotationMatrix()
    return float(np.arccos(np.clip(rotation[2, 2], -1.0, 1.0)))


class BalanceHold:
    """Leg joint PD + wheel LQR on the planar wheeled inverted pendulum (state θ, θ̇, x, ẋ).

    Planar model (x: wheel-centre position, θ: body pitch, τ: total wheel torque):
        (m_w + m_b + I_w / r²) ẍ + m_b l θ̈ = τ / r
        m_b l ẍ + (m_b l² + I_b) θ̈ - m_b g l θ = -τ
    """

    def __init__(
        self,
        robot: RobotModel,
        pd_frequency_hz: float = 20.0,
        acceleration: float = 0.0,
        top_speed: float = 0.0,
    ) -> None:
        self.acceleration, self.top_speed = acceleration, top_speed  # [m/s^2], [m/s] speed ramp
        model, data = robot.pin_model, robot.pin_model.createData()
        q0 = robot.nominal_configuration()
        mass = pin.crba(model, data, q0)
        mass = np.triu(mass) + np.triu(mass, 1).T
        # PD gains from the apparent inertia of each joint (1 / (M⁻¹)_ii): critically damped at
        # pd_frequency_hz, which keeps explicit integration at 1 ms stable on the light joints.
        apparent = 1.0 / np.diag(np.linalg.inv(mass))[robot.actuated_idx_v]
        omega = 2.0 * np.pi * pd_frequency_hz
        self.kp, self.kd = apparent * omega**2, 2.0 * apparent * omega
        self.wheels = list(robot.wheel_joint_indices)
        self.legs = [i for i in range(robot.num_actuated) if i not in self.wheels]
        self.posture = robot.nominal_joint_positions()
        self.pitch_nominal = pitch_of(q0[3:7])
        self.radius = robot.wheel_radius

        wheel_inertia = model.inertias[model.getJointId(robot.wheel_joint_names[0])]
        m_w, i_w = 2.0 * wheel_inertia.mass, 2.0 * wheel_inertia.inertia[1, 1]
        m_t = robot.total_mass
        m_b = m_t - m_w
        pin.ccrba(model, data, q0, np.zeros(robot.nv))
        com = pin.centerOfMass(model, data, q0)
        length = (com[2] * m_t - m_w * self.radius) / m_b - self.radius  # [m] axle to body CoM
        i_b = data.Ig.inertia[1, 1]
        r = self.radius
        inertia = np.array([[m_w + m_b + i_w / r**2, m_b * length], [m_b * length, m_b * length**2 + i_b]])
        inv = np.linalg.inv(inertia)
        a = np.zeros((4, 4))  # state [θ, θ̇, x, ẋ]
        b = np.zeros((4, 1))
        a[0, 1] = a[2, 3] = 1.0
        from_tilt = inv @ np.array([0.0, m_b * GRAVITY * length])
        from_torque = inv @ np.array([1.0 / r, -1.0])
        a[1, 0], a[3, 0] = from_tilt[1], from_tilt[0]
        b[1, 0], b[3, 0] = from_torque[1], from_torque[0]
        q_cost, r_cost = np.diag([10.0, 1.0, 10.0, 10.0]), np.array([[1.0]])
        p = solve_continuous_are(a, b, q_cost, r_cost)
        self.gain = np.linalg.solve(r_cost, b.T @ p)[0]  # τ = -K s
        self.wheel_angle_start: np.ndarray | None = None

    def __call__(self, readings: SensorReadings) -> np.ndarray:
        q_j, v_j = readings.joint_position, readings.joint_velocity
        tau = np.zeros_like(q_j)
        tau[self.legs] = (
            self.kp[self.legs] * (self.posture[self.legs] - q_j[self.legs])
            - self.kd[self.legs] * v_j[self.legs]
        )
        if self.wheel_angle_start is None:
            self.wheel_angle_start = q_j[self.wheels].copy()
        tilt = pitch_of(readings.imu_quaternion_xyzw) - self.pitch_nominal
        rate = readings.imu_gyro_base[1]
        # odometry: the wheel's angle in the world is the joint angle plus the body pitch
        x = self.radius * (np.mean(q_j[self.wheels] - self.wheel_angle_start) + tilt)
        x_dot = self.radius * (np.mean(v_j[self.wheels]) + rate)
        x_ref, v_ref = self.reference(readings.time_s)
        tau[self.wheels] = -0.5 * self.gain @ np.array([tilt, rate, x - x_ref, x_dot - v_ref])
        return tau

    def reference(self, t: float) -> tuple[float, float]:
        """Forward position [m] and speed [m/s] of a ramp to ``top_speed`` at ``acceleration``."""
        if self.acceleration <= 0.0:
            return 0.0, 0.0
        t_ramp = self.top_speed / self.acceleration
        if t < t_ramp:
            return 0.5 * self.acceleration * t * t, self.acceleration * t
        return 0.5 * self.top_speed * t_ramp + self.top_speed * (t - t_ramp), self.top_speed


def run(sim: SimBackend, controller, duration_s: float, every_s: float = 0.05):
    """Closed loop at the physics rate; yields the ground truth every ``every_s``."""
    steps, stride = int(round(duration_s / sim.physics_dt)), int(round(every_s / sim.physics_dt))
    for k in range(steps):
        if controller is not None:
            sim.set_torques(controller(sim.read_sensors()))
        sim.step(1)
        if (k + 1) % stride == 0:
            yield sim.ground_truth()


def random_state(robot: RobotModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    lower = np.where(np.isfinite(robot.position_lower), robot.position_lower, -np.pi)
    upper = np.where(np.isfinite(robot.position_upper), robot.position_upper, np.pi)
    joints = rng.uniform(lower + 0.05, upper - 0.05)
    quat = pin.Quaternion(pin.SE3.Random().rotation).coeffs()
    q = robot.configuration(np.array([0.3, -0.2, 2.0]), quat, joints)  # in the air: no contact
    v = rng.normal(0.0, 1.0, robot.nv)
    return q, v


# ---------------------------------------------------------------------- conventions
@pytest.mark.parametrize("name", SIMS)
def test_backends_implement_the_protocol(robot: RobotModel, name: str) -> None:
    sim = make_backend(name, robot, Terrain.flat(), SimConfig(physics_dt=0.002))
    assert isinstance(sim, SimBackend)
    assert sim.physics_dt == 0.002
    sim.step(3)
    assert sim.read_sensors().time_s == pytest.approx(0.006)
    sim.close()


@pytest.mark.parametrize("name", SIMS)
def test_reset_ground_truth_round_trip_and_sensors(robot: RobotModel, name: str) -> None:
    sim = make_backend(name, robot, Terrain.flat())
    rng = np.random.default_rng(5)
    for _ in range(3):
        q, v = random_state(robot, rng)
        sim.reset(q, v)
        q_sim, v_sim = sim.ground_truth()
        np.testing.assert_allclose(q_sim[0:3], q[0:3], atol=ATOL)
        sign = np.sign(q_sim[3:7] @ q[3:7])  # q and -q are the same rotation
        np.testing.assert_allclose(sign * q_sim[3:7], q[3:7], atol=ATOL)
        np.testing.assert_allclose(q_sim[7:], q[7:], atol=ATOL)
        np.testing.assert_allclose(v_sim, v, atol=ATOL)

        readings = sim.read_sensors()
        assert readings.time_s == 0.0
        sign = np.sign(readings.imu_quaternion_xyzw @ q[3:7])
        np.testing.assert_allclose(sign * readings.imu_quaternion_xyzw, q[3:7], atol=ATOL)
        np.testing.assert_allclose(readings.imu_gyro_base, v[3:6], atol=ATOL)
        np.testing.assert_allclose(readings.joint_position, robot.joint_positions(q), atol=ATOL)
        np.testing.assert_allclose(readings.joint_velocity, v[robot.actuated_idx_v], atol=ATOL)

        sim.step(5)  # free flight: the readings follow the state
        q_sim, v_sim = sim.ground_truth()
        readings = sim.read_sensors()
        assert readings.time_s == pytest.approx(5 * sim.physics_dt)
        sign = np.sign(readings.imu_quaternion_xyzw @ q_sim[3:7])
        np.testing.assert_allclose(sign * readings.imu_quaternion_xyzw, q_sim[3:7], atol=ATOL)
        np.testing.assert_allclose(readings.imu_gyro_base, v_sim[3:6], atol=ATOL)

        sim.reset(q)  # at rest in free fall, the whole body falls with g: no specific force
        sim.step(5)
        assert np.linalg.norm(sim.read_sensors().imu_accelerometer_base) < 1e-3
    sim.close()


@pytest.mark.parametrize("name", SIMS)
def test_torques_are_clamped_at_the_urdf_limits(robot: RobotModel, name: str) -> None:
    sim = make_backend(name, robot, Terrain.flat())
    sim.set_torques(np.full(robot.num_actuated, 1e4))
    sim.step(1)
    np.testing.assert_allclose(sim.read_sensors().joint_torque, robot.effort_limit)
    with pytest.raises(ValueError):
        sim.set_torques(np.full(robot.num_actuated, np.nan))
    sim.close()


@pytest.mark.parametrize("name", SIMS)
def test_motors_stop_pushing_at_the_velocity_limit(robot: RobotModel, name: str) -> None:
    sim = make_backend(name, robot, Terrain.flat())
    q = robot.nominal_configuration()
    q[2] += 3.0  # a free-spinning wheel, in the air
    sim.reset(q)
    wheel = robot.wheel_joint_indices[0]
    tau = np.zeros(robot.num_actuated)
    tau[wheel] = 5.0  # [N m] ~ 1500 rad/s^2 on the bare wheel
    sim.set_torques(tau)
    speeds = []
    for _ in range(150):
        sim.step(1)
        speeds.append(sim.read_sensors().joint_velocity[wheel])
    limit = robot.velocity_limit[wheel]
    assert limit - 5.0 < max(speeds) < limit + 5.0, f"{name}: wheel reached {max(speeds):.1f} rad/s"
    assert sim.read_sensors().joint_torque[wheel] in (0.0, 5.0)
    sim.close()


@pytest.mark.parametrize("name", SIMS)
def test_sensor_noise_is_seeded(robot: RobotModel, name: str) -> None:
    noise = SensorNoise(
        gyro=0.01, accelerometer=0.1, orientation=0.01, joint_position=0.001, joint_velocity=0.01, seed=3
    )
    sim = make_backend(name, robot, Terrain.flat(), SimConfig(noise=noise))
    first = [sim.read_sensors() for _ in range(200)]
    q, v = sim.ground_truth()
    errors = np.array([r.joint_position - robot.joint_positions(q) for r in first])
    assert np.std(errors) == pytest.approx(0.001, rel=0.15)
    gyro_errors = np.array([r.imu_gyro_base - v[3:6] for r in first])
    assert np.std(gyro_errors) == pytest.approx(0.01, rel=0.15)
    sim.reset(q, v)  # the noise generator restarts with the seed
    again = sim.read_sensors()
    np.testing.assert_array_equal(again.joint_position, first[0].joint_position)
    sim.close()


# ---------------------------------------------------------------------- physics sanity
@pytest.mark.parametrize("name", SIMS)
def test_zero_torque_collapses(robot: RobotModel, name: str) -> None:
    sim = make_backend(name, robot, Terrain.flat())
    z_start = sim.ground_truth()[0][2]
    heights = []
    for q, _ in run(sim, None, 1.5, every_s=0.01):
        heights.append(q[2])
        forces = [c.normal_force for c in sim.contacts()]
        assert all(f >= 0.0 for f in forces), f"{name}: negative contact normal force in {forces}"
    assert z_start > 0.85
    assert min(heights) < z_start - 0.3, f"{name}: base only dropped to {min(heights):.3f} m"
    sim.close()


@pytest.mark.parametrize("name", SIMS)
def test_balance_hold_keeps_the_robot_up_on_its_wheels(robot: RobotModel, name: str) -> None:
    sim = make_backend(name, robot, Terrain.flat())
    controller = BalanceHold(robot)
    q_start = sim.ground_truth()[0]
    bodies: set[str] = set()
    for q, _ in run(sim, controller, 3.0):
        assert q[2] > q_start[2] - 0.03, f"{name}: base sank to {q[2]:.3f} m"
        assert tilt_of(q[3:7]) < 0.15, f"{name}: tilted {tilt_of(q[3:7]):.3f} rad"
        contacts = sim.contacts()
        bodies |= {c.robot_body for c in contacts}
        assert {c.other for c in contacts} <= {"floor"}
    assert bodies == set(robot.wheel_frame_names), f"{name}: bodies touching the ground: {bodies}"
    q, v = sim.ground_truth()
    assert np.linalg.norm(q[0:2] - q_start[0:2]) < 0.3, f"{name}: drifted {q[0:2] - q_start[0:2]}"
    # standing still: the accelerometer reads gravity's reaction, about 9.81 m/s^2 upward
    readings = sim.read_sensors()
    rotation = pin.Quaternion(readings.imu_quaternion_xyzw).toRotationMatrix()
    np.testing.assert_allclose(rotation @ readings.imu_accelerometer_base, [0, 0, GRAVITY], atol=0.5)
    slip = sim.wheel_contact_slip()  # type: ignore[attr-defined]
    assert np.all(np.isfinite(slip)) and np.all(slip < 0.05)
    sim.close()


@pytest.mark.parametrize("name", SIMS)
def test_wheels_roll_fast_without_slipping(robot: RobotModel, name: str) -> None:
    """Ramp to 4.5 m/s (wheels at ~56 rad/s) under the balance law: no slip at speed
    (docs/architecture.md, "Simulators")."""
    sim = make_backend(name, robot, Terrain.flat())
    controller = BalanceHold(robot, acceleration=1.5, top_speed=4.5)
    speeds, slips = [], []
    for q, v in run(sim, controller, 3.8, every_s=0.1):
        assert q[2] > 0.85 and tilt_of(q[3:7]) < 0.35, f"{name}: fell at x = {q[0]:.2f} m"
        assert {c.robot_body for c in sim.contacts()} == set(robot.wheel_frame_names)
        speeds.append(v[0])
        slips.append(np.nanmax(sim.wheel_contact_slip()))  # type: ignore[attr-defined]
    assert max(speeds) > 4.3, f"{name}: top speed {max(speeds):.2f} m/s"
    assert max(slips) < 0.1, f"{name}: wheel slip up to {max(slips):.3f} m/s"
    q, _ = sim.ground_truth()
    assert abs(q[1]) < 0.2, f"{name}: lateral drift {q[1]:.3f} m"
    sim.close()


@pytest.mark.parametrize("name", SIMS)
def test_external_force_changes_the_momentum(robot: RobotModel, name: str) -> None:
    sim = make_backend(name, robot, Terrain.flat())
    pin.seed(1)  # random_state's orientation comes from Pinocchio's generator: the same pose every run
    q, _ = random_state(robot, np.random.default_rng(1))
    sim.reset(q, np.zeros(robot.nv))
    force, duration = np.array([60.0, -30.0, 0.0]), 0.1  # [N], [s]
    sim.apply_external_force("pelvis", force, duration)
    sim.step(int(round(0.2 / sim.physics_dt)))  # in free flight
    q_end, v_end = sim.ground_truth()
    data = robot.pin_model.createData()
    pin.centerOfMass(robot.pin_model, data, q_end, v_end)
    com_velocity = data.vcom[0].copy()  # [m/s] world frame
    expected = force * duration / robot.total_mass + np.array([0.0, 0.0, -GRAVITY * 0.2])
    # one physics step more or less of push would be 0.0023 m/s off in x
    np.testing.assert_allclose(com_velocity[:2], expected[:2], atol=1e-3)
    assert com_velocity[2] == pytest.approx(expected[2], abs=1e-2)
    with pytest.raises(ValueError):
        sim.apply_external_force("no_such_link", force, duration)
    sim.close()


@pytest.mark.parametrize("name", SIMS)
def test_contacts_name_the_box_the_robot_stands_on(robot: RobotModel, name: str) -> None:
    platform = Box("platform", (0.0, 0.0, 0.05), (2.0, 2.0, 0.1))
    sim = make_backend(name, robot, Terrain(boxes=(platform,)))
    q = robot.nominal_configuration()
    q[2] += 0.1
    sim.reset(q)
    for _ in run(sim, BalanceHold(robot), 0.5, every_s=0.5):
        pass
    contacts = sim.contacts()
    assert {c.robot_body for c in contacts} == set(robot.wheel_frame_names)
    assert {c.other for c in contacts} == {"platform"}
    assert sum(c.normal_force for c in contacts) == pytest.approx(robot.total_mass * GRAVITY, rel=0.1)
    for c in contacts:
        assert c.position_world[2] == pytest.approx(0.1, abs=0.005)
    sim.close()


# ---------------------------------------------------------------------- terrain in the simulators
@pytest.mark.parametrize("name", SIMS)
def test_simulated_ground_matches_terrain_height(robot: RobotModel, name: str) -> None:
    field = perlin_heightfield(0.08, seed=4, size_x=6.0, size_y=4.0, resolution=0.1, centre_xy=(3.0, 0.0))
    terrain = Terrain(heightfield=field, boxes=(Box("obstacle", (-2.0, 1.0, 0.04), (0.5, 0.5, 0.08)),))
    sim = make_backend(name, robot, terrain)
    rng = np.random.default_rng(0)
    cols = rng.integers(1, field.ncol - 1, 25)
    rows = rng.integers(1, field.nrow - 1, 25)
    xs = field.x_min + cols * field.size_x / (field.ncol - 1)
    ys = field.y_min + rows * field.size_y / (field.nrow - 1)
    for x, y in zip(xs, ys, strict=True):  # grid points: exact in every triangulation
        assert sim.ray_height(x, y) == pytest.approx(terrain.height_at(x, y), abs=1e-3)  # type: ignore[attr-defined]
    assert sim.ray_height(-2.0, 1.1) == pytest.approx(0.08, abs=1e-4)  # type: ignore[attr-defined]
    assert sim.ray_height(-3.0, -1.0) == pytest.approx(0.0, abs=1e-4)  # type: ignore[attr-defined]
    sim.close()


@pytest.mark.parametrize("name", SIMS)
def test_trench_is_a_gap_in_the_floor(robot: RobotModel, name: str) -> None:
    terrain = Terrain.with_trench(1.0, 0.3, 0.2, y_min=0.0, y_max=0.5)
    sim = make_backend(name, robot, terrain)
    assert sim.ray_height(1.15, 0.25) == pytest.approx(-0.2, abs=1e-4)  # type: ignore[attr-defined]
    assert sim.ray_height(1.15, -0.25) == pytest.approx(0.0, abs=1e-4)  # type: ignore[attr-defined]
    assert sim.ray_height(0.5, 0.25) == pytest.approx(0.0, abs=1e-4)  # type: ignore[attr-defined]
    # the robot stands on the slab floor with the wheels only
    sim.step(50)
    assert {c.robot_body for c in sim.contacts()} == set(robot.wheel_frame_names)
    assert {c.other for c in sim.contacts()} == {"floor"}
    sim.close()


@pytest.mark.parametrize("name", SIMS)
def test_robot_stands_on_the_heightfield_at_its_height(robot: RobotModel, name: str) -> None:
    field = perlin_heightfield(0.08, seed=6, size_x=6.0, size_y=4.0, resolution=0.05, centre_xy=(3.0, 0.0))
    terrain = Terrain(heightfield=field)
    # a spot where both wheels are high on the bumps and about level with each other
    xs = np.linspace(1.0, 5.0, 81)
    lefts = terrain.height_at(xs, 0.11)
    rights = terrain.height_at(xs, -0.11)
    k = int(np.argmax(np.minimum(lefts, rights) - 5.0 * np.abs(lefts - rights)))
    x = xs[k]
    ground = 0.5 * (lefts[k] + rights[k])
    assert ground > 0.02
    sim = make_backend(name, robot, terrain)
    q = robot.nominal_configuration(x=x)
    q[2] += max(lefts[k], rights[k]) + 0.002
    sim.reset(q)
    for _ in run(sim, BalanceHold(robot), 0.5, every_s=0.5):
        pass
    contacts = sim.contacts()
    assert {c.robot_body for c in contacts} == set(robot.wheel_frame_names)
    assert {c.other for c in contacts} == {"terrain"}
    for c in contacts:  # the contact points lie on the terrain surface
        assert c.position_world[2] == pytest.approx(terrain.height_at(*c.position_world[:2]), abs=0.01)
    sim.close()


def test_free_flight_agrees_between_simulators(robot: RobotModel) -> None:
    """Same rigid-body dynamics, same (semi-implicit Euler) integrator: the two simulators agree
    to ~1e-7 after 0.2 s of tumbling flight (joints moving, no contact, no joint limit hit)."""
    sims = [make_backend(name, robot, Terrain.flat()) for name in SIMS]
    rng = np.random.default_rng(3)
    for _ in range(2):
        q, v = random_state(robot, rng)
        v *= 0.5
        finals = []
        for sim in sims:
            sim.reset(q, v)
            sim.step(200)
            finals.append(sim.ground_truth())
        (q_mj, v_mj), (q_pb, v_pb) = finals
        np.testing.assert_allclose(q_mj, q_pb, atol=1e-5)
        np.testing.assert_allclose(v_mj, v_pb, atol=1e-5)
        assert np.abs(v_mj - v).max() > 0.1  # the state did change
    for sim in sims:
        sim.close()


@pytest.mark.parametrize("name", SIMS)
def test_spinning_wheels_slide_at_the_ground_friction(robot: RobotModel, name: str) -> None:
    """Both wheels driven at their torque limit from rest spin and slide: the ground's force on
    each tyre is on its friction cone, |f_t| = μ f_n, with μ the world's (``SimConfig.friction``).
    In PyBullet this found the links' friction left at its 0.5 default (μ/2 at the wheels) by a
    ``changeDynamics`` call that also carried body-level keys (``_configure_dynamics``)."""
    mu = 0.6
    sim = make_backend(name, robot, Terrain.flat(), SimConfig(friction=mu))
    sim.reset(robot.nominal_configuration())
    tau = np.zeros(robot.num_actuated)
    tau[list(robot.wheel_joint_indices)] = robot.effort_limit[list(robot.wheel_joint_indices)]
    sim.set_torques(tau)
    sim.step(20)
    ratios: list[float] = []
    for _ in range(20):  # the unactuated legs bounce on the stiff contacts: a tick in touch
        sim.step()
        ratios = [np.hypot(*f_t) / f_n for f_n, f_t in tyre_forces(sim, name) if f_n > 1.0]
        if ratios:
            break
    assert ratios and np.allclose(ratios, mu, rtol=0.05), ratios
    sim.close()


def tyre_forces(sim, name: str) -> list[tuple[float, tuple[float, float]]]:  # noqa: ANN001
    """(normal force [N], the two tangential components [N]) of each contact the simulator lists."""
    if name == "mujoco":
        import mujoco

        m, d, force = sim.mj_model, sim.mj_data, np.zeros(6)
        out = []
        for k in range(d.ncon):
            mujoco.mj_contactForce(m, d, k, force)
            out.append((force[0], (force[1], force[2])))
        return out
    import pybullet as p

    points = p.getContactPoints(sim.robot_id, physicsClientId=sim.client)
    return [(pt[9], (pt[10], pt[12])) for pt in points]


def test_mujoco_referee_contacts_is_the_referees(robot: RobotModel) -> None:
    """MujocoBackend.referee_contacts (one compiled call on MuJoCo's contact arrays) gives the
    referee's classification of contacts() and wheel_contact_slip()'s slip at every step of a
    fall without torques beside a low box under the left wheel: wheels on the floor, a wheel on
    the box (an obstacle contact), then the base and legs on the floor; each outcome must occur,
    or the comparison proved nothing."""
    from rollwalk.referee import WHEEL_CONTACT_FORCE_MIN, Referee
    from rollwalk.scenarios.scenario import FallConfig

    q0 = robot.nominal_configuration()
    sim = make_backend("mujoco", robot, Terrain.flat())
    sim.reset(q0)
    left = sim.mj_data.xpos[sim._wheel_body_ids[0]].copy()  # the left wheel's centre
    sim.close()
    # a 2 cm slab under the left wheel only (the right wheel stands on the floor)
    box = Box("obstacle", (float(left[0]), float(left[1]), 0.01), (0.3, 0.08, 0.02))
    terrain = Terrain(boxes=(box,))
    sim = make_backend("mujoco", robot, terrain)
    referee = Referee(robot, terrain, FallConfig())
    q = q0.copy()
    q[2] += 0.03  # above the slab: the robot drops onto it
    sim.reset(q)
    sim.set_torques(np.zeros(robot.num_actuated))
    seen = {"left": False, "right": False, "non_wheel": False, "obstacle": False, "slip": False}
    for _ in range(2500):
        sim.step()
        wheels, non_wheel, obstacle, slip = sim.referee_contacts(WHEEL_CONTACT_FORCE_MIN)
        ref_wheels, ref_non_wheel, ref_obstacle = referee.classify_contacts(sim.contacts())
        assert wheels.dtype == ref_wheels.dtype and np.array_equal(wheels, ref_wheels)
        assert (non_wheel, obstacle) == (ref_non_wheel, ref_obstacle)
        np.testing.assert_array_equal(slip, sim.wheel_contact_slip())  # the same floats, NaN alike
        seen["left"] |= bool(wheels[0])
        seen["right"] |= bool(wheels[1])
        seen["non_wheel"] |= non_wheel
        seen["obstacle"] |= obstacle
        seen["slip"] |= bool(np.nanmax(slip, initial=0.0) > 1e-3)
    sim.close()
    assert all(seen.values()), seen
