"""Disturbances and model error (issue 14), tested with physics: an impulse changes the CoM
velocity by Δv, mass scaling changes the simulated mass by the factor, the actuation delay
shifts the applied torques by exactly n ticks; and the config keys' parsing and validation."""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin
import pytest

from rollwalk.config import apply_overrides, load_toml
from rollwalk.errors import ConfigError
from rollwalk.robot import RobotModel
from rollwalk.scenarios import get_scenario
from rollwalk.scenarios.scenario import ScenarioConfig
from rollwalk.sim import make_backend
from rollwalk.sim.backend import SimConfig
from rollwalk.sim.disturbances import Disturbances, PushConfig, actuation_delay_ticks
from rollwalk.sim.mismatch import ModelMismatch, mismatched_urdf, simulated_mass, urdf_total_mass

SIMS = ["mujoco", "pybullet"]


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.default()


def _com_velocity(robot: RobotModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    pin.centerOfMass(robot.pin_model, robot.data, q, v)
    return robot.data.vcom[0].copy()


def _config(*overrides: str) -> ScenarioConfig:
    config = get_scenario("stand").defaults()
    apply_overrides(config, overrides)
    return get_scenario("stand").prepare(config)


@pytest.mark.parametrize("name", SIMS)
def test_push_changes_the_com_velocity_by_delta_v(robot: RobotModel, name: str) -> None:
    """Free fall (no contact, zero torques): only the push changes the momentum, so just after
    the push the CoM velocity's x, y have changed by Δv, z by Δv_z − g t.

    A moderate Δv: a hard sagittal push at the pelvis spins the limp robot, and the measured
    change then departs from Δv quadratically (Δv_x = 0.4 m/s: +0.02 m/s in z, both simulators
    alike, for 5 or 50 ms pushes; not explained yet, docs/robustness.md)."""
    config = _config("push.time_s=0.01", "push.delta_v=0.15,-0.1,0.05", "push.duration_s=0.02")
    sim = make_backend(name, robot, config=SimConfig(physics_dt=config.timing.physics_dt))
    try:
        q0 = robot.nominal_configuration()
        q0[2] += 3.0  # high in the air
        sim.reset(q0, np.zeros(robot.nv))
        dist = Disturbances(config, sim, robot, robot.total_mass)
        before = _com_velocity(robot, *sim.ground_truth())
        dt = config.timing.control_dt
        ticks = int(round(0.031 / dt))  # the push ends at 0.03 s
        for k in range(ticks):
            tau, _ = dist.tick(k * dt, np.zeros(robot.num_actuated))
            sim.set_torques(tau)
            sim.step(1)
        after = _com_velocity(robot, *sim.ground_truth())
        change = after - before
        change[2] += 9.81 * ticks * dt
        np.testing.assert_allclose(change, [0.15, -0.1, 0.05], atol=0.004)
    finally:
        sim.close()


def test_push_force_is_logged_and_scheduled(robot: RobotModel) -> None:
    """The force is m Δv / T on the ticks of the push, zero before and after; several pushes."""

    class Recorder:
        def __init__(self) -> None:
            self.calls: list[tuple[str, np.ndarray, float]] = []

        def apply_external_force(self, body: str, force: np.ndarray, duration: float) -> None:
            self.calls.append((body, force.copy(), duration))

    config = _config()
    config.pushes = [
        PushConfig(time_s=0.2, delta_v=(0.0, 0.3, 0.0), duration_s=0.1, body="left_shank"),
        PushConfig(time_s=0.05, delta_v=(0.5, 0.0, 0.0), duration_s=0.02),
    ]
    config.validate()
    sim = Recorder()
    dist = Disturbances(config, sim, robot, 30.0)
    forces = np.array([dist.tick(k * 0.001, np.zeros(12))[1] for k in range(400)])
    assert [c[0] for c in sim.calls] == [robot.base_frame_name, "left_shank"]
    np.testing.assert_allclose(sim.calls[0][1], [30.0 * 0.5 / 0.02, 0, 0])
    pushed = np.flatnonzero(np.linalg.norm(forces, axis=1) > 0)
    assert pushed[0] == 50 and pushed[-1] == 299
    assert np.count_nonzero(forces[:, 0]) == 20 and np.count_nonzero(forces[:, 1]) == 100
    summary = dist.summary()
    np.testing.assert_allclose(summary["pushes"][1]["impulse_Ns"], [0.0, 9.0, 0.0], atol=1e-9)


def test_actuation_delay_shifts_the_torques_by_exactly_n_ticks(robot: RobotModel) -> None:
    config = _config("timing.actuation_delay_s=0.003")
    dist = Disturbances(config, None, robot, robot.total_mass)
    assert dist.delay_ticks == 3
    rng = np.random.default_rng(0)
    commanded = rng.normal(size=(20, robot.num_actuated))
    sent = np.array([dist.tick(k * 0.001, tau)[0] for k, tau in enumerate(commanded)])
    np.testing.assert_array_equal(sent[:3], 0.0)
    np.testing.assert_array_equal(sent[3:], commanded[:-3])


def test_actuation_delay_in_the_closed_loop(robot: RobotModel) -> None:
    """In a real (short) run the simulator receives the logged WBC torques 2 ticks late."""
    from rollwalk.loop import ClosedLoop

    config = get_scenario("stand").defaults()
    apply_overrides(config, ["timing.actuation_delay_s=0.002", "duration_s=0.03"])
    loop = ClosedLoop(config, robot=robot)
    sent: list[np.ndarray] = []
    set_torques = loop.sim.set_torques
    loop.sim.set_torques = lambda tau: (sent.append(np.array(tau)), set_torques(tau))[1]
    try:
        log = loop.run()
    finally:
        loop.close()
    tau = log["tau"][: log.size]
    sent_array = np.array(sent)
    np.testing.assert_array_equal(sent_array[:2], 0.0)
    np.testing.assert_array_equal(sent_array[2:], tau[:-2])


def test_a_delay_off_the_control_grid_is_rounded_with_a_note(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="rollwalk.sim.disturbances"):
        assert actuation_delay_ticks(0.0026, 0.001) == 3
    assert "rounded to 3 tick" in caplog.text
    assert actuation_delay_ticks(0.004, 0.001) == 4


@pytest.mark.parametrize("name", SIMS)
def test_mass_scaling_changes_the_simulated_mass(robot: RobotModel, name: str) -> None:
    mismatch = ModelMismatch(mass_scale=1.2, body_mass_scale={"pelvis": 1.5}, com_offset=(0.02, -0.01, 0.0))
    pelvis = robot.pin_model.inertias[robot.pin_model.getJointId("root_joint")]
    expected = 1.2 * robot.total_mass + 1.2 * 0.5 * pelvis.mass
    assert simulated_mass(robot, mismatch) == pytest.approx(expected)
    sim = make_backend(name, robot, config=SimConfig(mismatch=mismatch))
    try:
        if name == "mujoco":
            m = sim.mj_model
            total = float(m.body_mass.sum())
            bid = m.body("pelvis").id
            com = m.body_ipos[bid]
            pelvis_inertia = m.body_inertia[bid]
        else:
            import pybullet as p

            links = [-1, *range(p.getNumJoints(sim.robot_id, physicsClientId=sim.client))]
            info = {j: p.getDynamicsInfo(sim.robot_id, j, physicsClientId=sim.client) for j in links}
            total = sum(i[0] for i in info.values())
            com = np.array(info[-1][3])
            pelvis_inertia = np.array(info[-1][2])
        assert total == pytest.approx(expected, rel=1e-6)
        np.testing.assert_allclose(com, [0.02, -0.01, 0.0], atol=1e-9)
        # inertia scales with the mass (same shapes, denser material)
        nominal = np.diag(pelvis.inertia)
        np.testing.assert_allclose(np.sort(pelvis_inertia), np.sort(1.8 * nominal), rtol=1e-6)
    finally:
        sim.close()


def test_nominal_mismatch_keeps_the_robots_own_urdf(robot: RobotModel) -> None:
    assert mismatched_urdf(robot.urdf_path, ModelMismatch(), "pelvis") == robot.urdf_path
    path = mismatched_urdf(robot.urdf_path, ModelMismatch(mass_scale=0.8), "pelvis")
    assert urdf_total_mass(path) == pytest.approx(0.8 * robot.total_mass)


def test_pushes_from_a_toml_list(tmp_path) -> None:  # noqa: ANN001
    path = tmp_path / "pushes.toml"
    path.write_text(
        "[[pushes]]\ntime_s = 1.0\ndelta_v = [0.3, 0.0, 0.0]\n\n"
        '[[pushes]]\ntime_s = 2.0\ndelta_v = [0.0, -0.2, 0.0]\nduration_s = 0.05\nbody = "left_shank"\n\n'
        "[mismatch]\nmass_scale = 1.2\ncom_offset = [0.01, 0.0, 0.0]\n"
        "[mismatch.body_mass_scale]\npelvis = 0.9\n"
    )
    config = get_scenario("stand").defaults()
    load_toml(config, path)
    config = get_scenario("stand").prepare(config)
    assert [p.time_s for p in config.pushes] == [1.0, 2.0]
    assert config.pushes[1].body == "left_shank" and config.pushes[1].duration_s == 0.05
    assert config.pushes[0].duration_s == 0.1
    assert config.mismatch.body_mass_scale == {"pelvis": 0.9}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[pushes]]\ntime_s = 1.0\ndelta_vv = [0.3, 0.0, 0.0]\n", "pushes[0].delta_vv"),
        ("[[pushes]]\ntime_s = 1.0\ndelta_v = [0.3, 0.0]\n", "expected 3 values"),
        ("pushes = 3\n", "expected a list"),
        ("[[pushes]]\ntime_s = 1.0\n[[pushes]]\ntime_s = 1.05\n", "pushes overlap"),
        ("[[pushes]]\ntime_s = nan\n", "finite"),
        ('[[pushes]]\ntime_s = 1.0\nbody = "tail"\n', "not a robot link"),
    ],
)
def test_bad_push_lists_are_one_line_errors(tmp_path, text: str, message: str) -> None:  # noqa: ANN001
    path = tmp_path / "bad.toml"
    path.write_text(text)
    config = get_scenario("stand").defaults()
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")) as exc:
        load_toml(config, path)
        get_scenario("stand").prepare(config)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("push.delta_v=nan,0,0", "finite"),
        ("push.delta_v=9,0,0", "push.delta_v"),
        ("push.duration_s=-0.1", "push.duration_s"),
        ("push.time_s=-1", "push.time_s"),
        ("push.speed=1", "unknown config key"),
        ("mismatch.mass_scale=0", "mismatch.mass_scale"),
        ("mismatch.mass_scale=nan", "finite"),
        ("mismatch.body_mass_scale.tail=1.1", "not a robot link"),
        ("mismatch.body_mass_scale.pelvis=-1", "mismatch.body_mass_scale.pelvis"),
        ("mismatch.com_offset=0.5,0,0", "mismatch.com_offset"),
        ("mismatch.com_offset=0.1,0", "expected 3 values"),
        ("timing.actuation_delay_s=-0.001", "timing.actuation_delay_s"),
        ("timing.actuation_delay_s=1", "timing.actuation_delay_s"),
        ("timing.delay_compensation_s=-0.001", "timing.delay_compensation_s"),
        ("timing.delay_compensation_s=nan", "finite"),
        ("noise.scale=-1", "noise.scale"),
        ("pushes=1", "list of tables"),
    ],
)
def test_bad_disturbance_settings_are_one_line_errors(override: str, message: str) -> None:
    config = get_scenario("stand").defaults()
    with pytest.raises(ConfigError, match=message) as exc:
        apply_overrides(config, [override])
        get_scenario("stand").prepare(config)
    assert "\n" not in str(exc.value)


def test_noise_scale_scales_every_sigma() -> None:
    from rollwalk.robot.sensors import SensorReadings
    from rollwalk.sim import SensorNoiseModel
    from rollwalk.sim.backend import SensorNoise

    clean = SensorReadings(
        0.0, np.array([0, 0, 0, 1.0]), np.zeros(3), np.zeros(3), np.zeros(4), np.zeros(4), np.zeros(4)
    )
    spread = []
    for scale in (1.0, 3.0, 0.0):
        model = SensorNoiseModel(SensorNoise(gyro=0.01, joint_velocity=0.1, seed=4, scale=scale))
        spread.append(np.std([model.apply(clean).joint_velocity for _ in range(300)]))
    assert spread[1] == pytest.approx(3 * spread[0])
    assert spread[2] == 0.0


@pytest.mark.parametrize(
    "sigmas",
    [
        {
            "orientation": 0.01,
            "gyro": 0.01,
            "accelerometer": 0.1,
            "joint_position": 1e-3,
            "joint_velocity": 0.1,
        },
        {"gyro": 0.01, "accelerometer": 0.1, "joint_position": 1e-3, "joint_velocity": 0.1},
        {"orientation": 0.02},
        {},
    ],
)
def test_compiled_noise_is_the_python_floats(sigmas: dict) -> None:
    """SensorNoiseModel.readings' compiled branch (sim.kernels.noisy_readings) against its Python
    branch, same seed: every field bitwise, over many ticks."""
    from rollwalk.sim import SensorNoiseModel
    from rollwalk.sim.backend import SensorNoise

    rng = np.random.default_rng(2)
    compiled = SensorNoiseModel(SensorNoise(seed=7, **sigmas))
    python = SensorNoiseModel(SensorNoise(seed=7, **sigmas))
    python.compiled = False
    for _ in range(50):
        quat = rng.normal(size=4)
        quat = tuple((quat / np.linalg.norm(quat)).tolist())
        clean = [rng.normal(size=3), rng.normal(size=3)] + [rng.normal(size=12) for _ in range(3)]
        a, b = compiled.readings(0.5, quat, *clean), python.readings(0.5, quat, *clean)
        assert compiled._compiled and not python._compiled
        for field in ("imu_quaternion_xyzw", "imu_gyro_base", "imu_accelerometer_base",
                      "joint_position", "joint_velocity", "joint_torque"):  # fmt: skip
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
