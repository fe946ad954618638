"""Pinocchio, MuJoCo and PyBullet load the same URDF: same mass, mass matrix and gravity, for
every known robot (the shipped one; Upkie and Cookie when their description packages are
installed: ``pip install 'rollwalk[robots]'``, else skipped). The third-party URDFs are read as
:mod:`rollwalk.robot.urdf_prep` prepares them (continuous wheels, MuJoCo's static-body fusion
off: without it MuJoCo drops 2.8 of Upkie's 5.34 kg).

Velocity conventions (all compared in Pinocchio's, ``v = [v_base, ω_base, q̇_joints]``):

* MuJoCo ``qvel = [v_world, ω_body, q̇]`` = T v with T = blockdiag(R, I, I):  M_pin = Tᵀ M_mj T,
  g_pin = Tᵀ g_mj.
* PyBullet ``calculateMassMatrix`` for a floating base uses ``[ω_base, v_base, q̇]`` (base
  frame, angular first): a permutation. PyBullet's floating-base ``calculateInverseDynamics``
  disagrees with both other engines on the base rows and its input layout is undocumented, so
  gravity torques come from a fixed-base copy (joint rows of the generalized gravity do not
  depend on whether the base is free). PyBullet's inverse dynamics ignores the base orientation
  (it assumes the identity), so the gravity vector is rotated into the base frame instead.

Tolerances reached: mass matrix and gravity agree to machine precision, ~5e-16 relative
(MuJoCo) and ~2e-15 (PyBullet), at random configurations; the tests assert 1e-10 relative, which
a 1 g mass change or a 1e-6 kg m² inertia change fails.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from robot_helpers import load_or_skip

from rollwalk.robot.model import RobotModel
from rollwalk.robot.spec import known_robots
from rollwalk.sim.terrain import Terrain

RELATIVE_TOLERANCE = 1e-10
# [kg] total masses of the URDFs as published (Upkie: the colleague's and upkie_description's figure)
EXPECTED_MASS = {"wheeled-biped": 26.1, "wheeled-biped-torso": 41.1, "upkie": 5.33922, "cookie": 6.3455344}


@pytest.fixture(scope="module", params=sorted(known_robots()))
def robot(request) -> RobotModel:
    return load_or_skip(request.param)


def random_configurations(robot: RobotModel, count: int = 5) -> list[np.ndarray]:
    rng = np.random.default_rng(42)
    out = []
    for _ in range(count):
        lower = np.where(np.isfinite(robot.position_lower), robot.position_lower, -np.pi)
        upper = np.where(np.isfinite(robot.position_upper), robot.position_upper, np.pi)
        joints = rng.uniform(lower, upper)
        quat = pin.Quaternion(pin.SE3.Random().rotation).coeffs()
        out.append(robot.configuration(rng.uniform(-1, 1, 3), quat, joints))
    return out


def pinocchio_mass_and_gravity(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    data = robot.pin_model.createData()
    mass = pin.crba(robot.pin_model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    gravity = pin.computeGeneralizedGravity(robot.pin_model, data, q).copy()
    return mass, gravity


def assert_close(actual: np.ndarray, expected: np.ndarray, what: str) -> None:
    scale = max(1.0, float(np.abs(expected).max()))
    error = float(np.abs(actual - expected).max())
    assert error <= RELATIVE_TOLERANCE * scale, f"{what}: max error {error:.3g} (scale {scale:.3g})"


# ---------------------------------------------------------------------- MuJoCo
def test_mujoco_total_mass(robot: RobotModel) -> None:
    from rollwalk.sim.mujoco_backend import MujocoBackend

    sim = MujocoBackend(robot, Terrain.flat())
    assert sim.mj_model.body_mass.sum() == pytest.approx(robot.total_mass, rel=1e-12)
    # docs/robot.md: 3.5 + 2 x 11.3 kg for the shipped robot
    assert robot.total_mass == pytest.approx(EXPECTED_MASS[robot.name], abs=1e-6)


def test_mujoco_mass_matrix_and_gravity(robot: RobotModel) -> None:
    from rollwalk.sim.mujoco_backend import MujocoBackend

    sim = MujocoBackend(robot, Terrain.flat())
    assert np.all(sim.mj_model.dof_armature == 0) and np.all(sim.mj_model.dof_damping == 0)
    for q in random_configurations(robot):
        sim.reset(q)
        mass_pin, gravity_pin = pinocchio_mass_and_gravity(robot, q)
        assert_close(sim.mass_matrix_pinocchio(), mass_pin, "MuJoCo mass matrix")
        assert_close(sim.gravity_pinocchio(), gravity_pin, "MuJoCo gravity")


# ---------------------------------------------------------------------- PyBullet
@pytest.fixture(scope="module")
def bullet(robot: RobotModel):
    import pybullet as p

    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    # the URDF as it is (fixed links kept apart: the base's CoM stays at its origin, which the
    # velocity permutation below assumes); the backend merges them, and
    # test_backends_agree_on_a_wheel_torque checks that the merged model moves as MuJoCo's does
    floating = p.loadURDF(str(robot.urdf_path), flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    fixed = p.loadURDF(
        str(robot.urdf_path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client
    )
    names = {
        p.getJointInfo(floating, j, physicsClientId=client)[1].decode(): j
        for j in range(p.getNumJoints(floating, physicsClientId=client))
    }
    order = [names[n] for n in robot.actuated_joint_names]
    yield p, client, floating, fixed, order
    p.disconnect(client)


def test_pybullet_total_mass(robot: RobotModel, bullet) -> None:
    p, client, floating, _, _ = bullet
    masses = [
        p.getDynamicsInfo(floating, link, physicsClientId=client)[0]
        for link in range(-1, p.getNumJoints(floating, physicsClientId=client))
    ]
    assert sum(masses) == pytest.approx(robot.total_mass, rel=1e-12)


def test_pybullet_mass_matrix_and_gravity(robot: RobotModel, bullet) -> None:
    p, client, floating, fixed, order = bullet
    assert order == sorted(order), "PyBullet joint order differs from actuated_joint_names"
    idx = robot.actuated_idx_v
    # v_bullet = T v_pinocchio: [ω_base, v_base, q̇]
    transform = np.zeros((robot.nv, robot.nv))
    transform[0:3, 3:6] = np.eye(3)
    transform[3:6, 0:3] = np.eye(3)
    transform[6 + np.arange(robot.num_actuated), idx] = 1.0
    for q in random_configurations(robot):
        joints = robot.joint_positions(q).tolist()
        for body in (floating, fixed):
            p.resetBasePositionAndOrientation(body, q[0:3], q[3:7], physicsClientId=client)
            for j, angle in zip(order, joints, strict=True):
                p.resetJointState(body, j, angle, 0.0, physicsClientId=client)
        mass_pin, gravity_pin = pinocchio_mass_and_gravity(robot, q)
        mass_bullet = np.array(p.calculateMassMatrix(floating, joints, physicsClientId=client))
        assert_close(transform.T @ mass_bullet @ transform, mass_pin, "PyBullet mass matrix")
        rotation = pin.Quaternion(q[3:7]).toRotationMatrix()  # pin.Quaternion(xyzw coeffs)
        p.setGravity(*(rotation.T @ [0.0, 0.0, -9.81]), physicsClientId=client)
        gravity_joints = np.array(
            p.calculateInverseDynamics(
                fixed, joints, [0.0] * robot.num_actuated, [0.0] * robot.num_actuated, physicsClientId=client
            )
        )
        p.setGravity(0, 0, -9.81, physicsClientId=client)
        assert_close(gravity_joints, gravity_pin[idx], "PyBullet joint gravity torques")


# ---------------------------------------------------------------------- both backends
def test_backends_agree_on_a_wheel_torque(robot: RobotModel) -> None:
    """The simulators' own models (MuJoCo without static-body fusion, PyBullet with its fixed
    links merged) move alike: from the nominal pose, the legs held by a PD, 0.1 N m on each
    wheel for 0.15 s spins the wheels and pitches the robot over by nearly the same amounts.
    Measured: the shipped robot and Upkie within 5 %; Cookie's PyBullet run spins 13 % faster
    (6.36 vs 5.63 rad/s; the contact models differ, the mass matrices agree), hence 15 %. Before
    PyBullet merged the fixed links, Upkie's wheels reached 0.25 rad/s there against 28 in MuJoCo."""
    from rollwalk.sim import make_backend
    from rollwalk.sim.backend import SensorNoise, SimConfig

    wheels = list(robot.wheel_joint_indices)
    nominal = robot.nominal_joint_positions()
    q0 = robot.nominal_configuration()
    # the same forward sense on both wheels: the sign of each wheel joint's axis along world y
    data = robot.pin_model.createData()
    pin.framesForwardKinematics(robot.pin_model, data, q0)
    signs = [np.sign(data.oMf[f].rotation[1, 1]) for f in robot.wheel_frame_ids]
    results = {}
    for name in ("mujoco", "pybullet"):
        sim = make_backend(name, robot, Terrain.flat(), SimConfig(physics_dt=0.001, noise=SensorNoise()))
        try:
            sim.reset(q0, np.zeros(robot.nv))
            for _ in range(150):
                q, v = sim.ground_truth()
                joints, rates = robot.joint_positions(q), v[robot.actuated_idx_v]
                tau = -50.0 * (joints - nominal) - 2.0 * rates
                tau[wheels] = [0.1 * s for s in signs]
                sim.set_torques(tau)
                sim.step(1)
            q, v = sim.ground_truth()
            results[name] = np.array([*v[robot.actuated_idx_v][wheels], v[4]])  # wheel rates, pitch rate
        finally:
            sim.close()
    assert np.abs(results["mujoco"]).min() > 0.3  # it did spin and tip
    np.testing.assert_allclose(results["pybullet"], results["mujoco"], rtol=0.15)


def test_pybullet_merged_model_matches_pinocchio(robot: RobotModel) -> None:
    """The URDF the PyBullet backend loads (fixed links merged by
    :func:`rollwalk.robot.urdf_merge.merged_urdf`, exact composite inertias) has Pinocchio's
    joint-space mass matrix and gravity torques; PyBullet's own ``URDF_MERGE_FIXED_LINKS`` was
    5 % (mass matrix) and 0.18 N m (gravity) off for Cookie. Fixed base: its inertial frame is
    rotated by the merge, and PyBullet's inverse dynamics takes gravity in that frame."""
    import pybullet as p

    from rollwalk.robot.urdf_merge import merged_urdf
    from rollwalk.sim.pybullet_backend import urdf_flags

    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(
            str(merged_urdf(robot.urdf_path)),
            useFixedBase=True,
            flags=urdf_flags(robot),
            physicsClientId=client,
        )
        assert p.getNumJoints(body, physicsClientId=client) == robot.num_actuated  # no fixed link left
        names = [
            p.getJointInfo(body, j, physicsClientId=client)[1].decode() for j in range(robot.num_actuated)
        ]
        assert names == list(robot.actuated_joint_names)
        inertial_xyzw = p.getDynamicsInfo(body, -1, physicsClientId=client)[4]
        rotation = np.array(p.getMatrixFromQuaternion(inertial_xyzw)).reshape(3, 3)
        p.setGravity(*(rotation.T @ [0.0, 0.0, -9.81]), physicsClientId=client)
        idx = robot.actuated_idx_v
        zeros = [0.0] * robot.num_actuated
        for q in random_configurations(robot):
            q[3:7] = [0.0, 0.0, 0.0, 1.0]  # the fixed base is upright
            joints = robot.joint_positions(q).tolist()
            for j, angle in enumerate(joints):
                p.resetJointState(body, j, angle, 0.0, physicsClientId=client)
            mass_pin, gravity_pin = pinocchio_mass_and_gravity(robot, q)
            mass_bullet = np.array(p.calculateMassMatrix(body, joints, physicsClientId=client))
            assert_close(mass_bullet, mass_pin[np.ix_(idx, idx)], "merged PyBullet mass matrix")
            gravity = np.array(p.calculateInverseDynamics(body, joints, zeros, zeros, physicsClientId=client))
            assert_close(gravity, gravity_pin[idx], "merged PyBullet gravity torques")
    finally:
        p.disconnect(client)


@pytest.mark.parametrize("name, points", [("upkie", 1), ("cookie", 1), ("wheeled-biped", 2)])
def test_mujoco_tyre_contact_points(name: str, points: int) -> None:
    """Where a level tyre touches flat ground in MuJoCo, the robot at its nominal pose 1 mm into
    the floor (Cookie's left wheel sits 0.5 mm above its right there): a round tread (Upkie's
    spec, a sphere) and a flat tread's contact patch (Cookie's spec: the sphere, with the patch's
    pivot friction) on one point of its mid-plane, a flat one on the URDF's cylinder (the shipped
    robot) on its two rims, ±w/2 along the axle — the rims that hold a differential drive's
    pivot (docs/robots.md "Steering")."""
    import mujoco

    from rollwalk.sim.mujoco_backend import MujocoBackend

    robot = load_or_skip(name)
    sim = MujocoBackend(robot, Terrain.flat())
    try:
        q = robot.nominal_configuration()
        q[2] -= 1e-3  # [m]
        sim.reset(q, np.zeros(robot.nv))
        m, d = sim.mj_model, sim.mj_data
        mujoco.mj_forward(m, d)
        wheel_bodies = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in robot.wheel_body_names]
        base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, robot.base_frame_name)
        pelvis_y = d.xmat[base].reshape(3, 3)[:, 1]  # the axles' direction
        for body in wheel_bodies:
            offsets = [
                float(np.dot(c.pos - d.xpos[body], pelvis_y))
                for c in d.contact[: d.ncon]
                if body in (m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2])
            ]
            assert len(offsets) == points, offsets
            half = 0.5 * robot.wheel_width
            expected = [0.0] if points == 1 else [-half, half]
            np.testing.assert_allclose(sorted(offsets), expected, atol=1e-3)  # [m]
    finally:
        sim.close()
