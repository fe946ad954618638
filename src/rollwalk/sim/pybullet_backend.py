"""PyBullet backend: the same URDF in a ``p.DIRECT`` physics server, torque-controlled.

Conventions handled here (docs/architecture.md, "Conventions" and "Simulators"):

* PyBullet quaternions are xyzw (as Pinocchio's); ``getBaseVelocity`` is in the **world** frame and
  refers to the base's centre of mass; both are converted to the pelvis origin and the base frame.
  (For the shipped URDF the pelvis CoM is at its origin, but the conversion is done anyway.)
* Continuous wheel joints report unwrapped angles.

Choices: ``URDF_USE_INERTIA_FROM_FILE`` (otherwise PyBullet recomputes the inertias from the
collision shapes); ``URDF_USE_IMPLICIT_CYLINDER`` (otherwise URDF cylinders become polygonal
convex hulls and the wheels bump and slip: ~0.3 m/s of slip at 2 m/s instead of ~0.02); the
default velocity motors are disabled (``VELOCITY_CONTROL`` with zero force); PyBullet's default
link damping (0.04) is removed; ``maxJointVelocity`` is 100 rad/s, above the 80 rad/s wheel
limit; cone friction on; 100 solver iterations. PyBullet combines friction as the product of the
two bodies' coefficients: robot links get 1.0 and the world gets μ (read back in a test; a
``changeDynamics`` call that carries a body-level key sets the base whatever link it names, so
those keys get a call of their own: before, every link but the base kept PyBullet's 0.5 and the
wheels rolled on μ/2). Torques are re-sent every
physics step (the velocity limit below depends on the current speed); external forces too, as
PyBullet clears them after each step.

Motors: the commanded torque is clamped at the URDF effort limit, and a joint at its URDF
velocity limit gets no torque that would drive it faster (``rollwalk.sim.motor_torques``); the
reported ``joint_torque`` is what was applied in the last step.

Read paths: the base state, joint states and contact points of the current state are queried from
PyBullet once and kept until the next ``step``/``reset`` (the state changes only there), so
``read_sensors``, ``ground_truth``, ``contacts`` and ``wheel_contact_slip`` share them.

The accelerometer is a finite difference of the pelvis-origin velocity over the last physics step
(PyBullet has no accelerometer): ``R^T ((v_k - v_{k-1}) / dt - g)``; right after ``reset`` it
reads the static value ``R^T (0, 0, 9.81)``.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from rollwalk.constants import GRAVITY
from rollwalk.robot.model import RobotModel
from rollwalk.robot.urdf_merge import merged_urdf
from rollwalk.rotations import rotation_from_quat_xyzw, world_to_base_floats, world_to_base_pair
from rollwalk.sim import (
    ConfigurationPacker,
    SensorNoiseModel,
    all_finite,
    at_speed_limit,
    motor_torques,
)
from rollwalk.sim.backend import Contact, SensorReadings, SimConfig, camera_view, resolve_setup
from rollwalk.sim.mismatch import mismatched_urdf
from rollwalk.sim.terrain import Terrain

GRAVITY_WORLD = np.array([0.0, 0.0, -GRAVITY])  # [m/s^2]
SOLVER_ITERATIONS = 100
MAX_JOINT_VELOCITY = 100.0  # [rad/s] PyBullet's own cap (its default is 100 as well)


def urdf_flags(robot: RobotModel) -> int:
    """``loadURDF`` flags: inertias from the file and implicit cylinders. A URDF with fixed
    joints (Upkie, Cookie) is loaded as :func:`rollwalk.robot.urdf_merge.merged_urdf` merges it
    (exact composite inertias), not with PyBullet's ``URDF_MERGE_FIXED_LINKS``, whose merged
    inertias put Cookie's joint-space mass matrix 5 % and its gravity torques 0.18 N m off
    Pinocchio's."""
    return p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_IMPLICIT_CYLINDER


def load_urdf(robot: RobotModel, client: int, fixed_base: bool = False, urdf_path=None) -> int:  # noqa: ANN001
    """``p.loadURDF`` of the robot (or of ``urdf_path``, e.g. its mismatched copy), its fixed
    links merged (:func:`rollwalk.robot.urdf_merge.merged_urdf`), with :func:`urdf_flags`;
    what PyBullet's C code prints on stdout while loading is silenced (stdout may be a JSON
    report)."""
    import os
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        return p.loadURDF(
            str(merged_urdf(robot.urdf_path if urdf_path is None else urdf_path)),
            basePosition=[0, 0, 1],
            useFixedBase=fixed_base,
            flags=urdf_flags(robot),
            physicsClientId=client,
        )
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class PybulletBackend:
    """The robot on a :class:`~rollwalk.sim.terrain.Terrain` in PyBullet (implements ``SimBackend``).

    Extras beyond the protocol: :attr:`client`, :attr:`robot_id`, :meth:`wheel_contact_slip`,
    :meth:`ray_height`, :meth:`joint_ids`.
    """

    def __init__(
        self, robot: RobotModel, terrain: Terrain | None = None, config: SimConfig | None = None
    ) -> None:
        self.robot = robot
        self.terrain, self.config, self.physics_dt, self._friction = resolve_setup(terrain, config)
        self.client = p.connect(p.DIRECT)
        try:
            c = self.client
            p.setGravity(*GRAVITY_WORLD, physicsClientId=c)
            p.setPhysicsEngineParameter(
                fixedTimeStep=self.physics_dt,
                numSubSteps=0,
                numSolverIterations=SOLVER_ITERATIONS,
                enableConeFriction=1,
                deterministicOverlappingPairs=1,
                physicsClientId=c,
            )
            self._world_label: dict[int, str] = {}
            self._build_terrain()
            urdf = mismatched_urdf(robot.urdf_path, self.config.mismatch, robot.base_frame_name)
            self.robot_id = load_urdf(robot, c, urdf_path=urdf)
            self._index_joints()
            self._configure_dynamics()
            self._noise = SensorNoiseModel(self.config.noise)
            self._pack_configuration = ConfigurationPacker(robot)
            self._tau_command = np.zeros(robot.num_actuated)  # [N m] clamped at the effort limits
            self._tau = np.zeros(robot.num_actuated)  # [N m] applied in the last step (speed limit too)
            self._push: tuple[int, np.ndarray, float] | None = None  # (link index, force, end time)
            self._time = 0.0
            self.reset(robot.nominal_configuration())
        except Exception:
            p.disconnect(self.client)
            raise

    # ------------------------------------------------------------------ building
    def _static_body(
        self,
        label: str,
        shape: int,
        position: list[float],
        orientation_xyzw=(0, 0, 0, 1),
        rgba=(0.45, 0.5, 0.45, 1.0),
        friction: float | None = None,
    ) -> int:
        c = self.client
        visual = -1
        body = p.createMultiBody(
            0.0, shape, visual, basePosition=position, baseOrientation=orientation_xyzw, physicsClientId=c
        )
        p.changeDynamics(
            body,
            -1,
            lateralFriction=self._friction if friction is None else friction,
            rollingFriction=0.0,
            spinningFriction=0.0,
            physicsClientId=c,
        )
        p.changeVisualShape(body, -1, rgbaColor=list(rgba), physicsClientId=c)
        self._world_label[body] = label
        return body

    def _build_terrain(self) -> None:
        c, terrain = self.client, self.terrain
        slabs = terrain.floor_slabs()
        if not slabs:
            plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
            self._static_body("floor", plane, [0, 0, 0])
        for slab in slabs:
            shape = p.createCollisionShape(
                p.GEOM_BOX, halfExtents=[0.5 * s for s in slab.size], physicsClientId=c
            )
            self._static_body(slab.name, shape, list(slab.centre_world))
        hf = terrain.heightfield
        if hf is not None:
            # Bullet's grid: "rows" along x (fastest index), "columns" along y; the shape is
            # centred at the mid-height of its data, hence the z offset of the body.
            shape = p.createCollisionShape(
                p.GEOM_HEIGHTFIELD,
                meshScale=[hf.size_x / (hf.ncol - 1), hf.size_y / (hf.nrow - 1), 1.0],
                heightfieldData=hf.heights.ravel().tolist(),
                numHeightfieldRows=hf.ncol,
                numHeightfieldColumns=hf.nrow,
                physicsClientId=c,
            )
            z_mid = 0.5 * (hf.heights.min() + hf.heights.max())
            self._static_body(
                "terrain", shape, [hf.centre_xy[0], hf.centre_xy[1], z_mid], rgba=(0.55, 0.5, 0.4, 1)
            )
        for box in terrain.boxes:
            shape = p.createCollisionShape(
                p.GEOM_BOX, halfExtents=[0.5 * s for s in box.size], physicsClientId=c
            )
            quat = [0.0, 0.0, np.sin(0.5 * box.yaw), np.cos(0.5 * box.yaw)]
            self._static_body(
                box.name, shape, list(box.centre_world), quat, rgba=(0.8, 0.35, 0.2, 1), friction=box.friction
            )

    def _index_joints(self) -> None:
        c, rid = self.client, self.robot_id
        by_name: dict[str, int] = {}
        self._link_names = {-1: self.robot.base_frame_name}
        for j in range(p.getNumJoints(rid, physicsClientId=c)):
            info = p.getJointInfo(rid, j, physicsClientId=c)
            by_name[info[1].decode()] = j
            self._link_names[j] = info[12].decode()
        missing = [n for n in self.robot.actuated_joint_names if n not in by_name]
        if missing:
            raise ValueError(f"PyBullet did not load joints {missing}")
        self._joint_ids = [by_name[n] for n in self.robot.actuated_joint_names]
        # with merged fixed links the tyre belongs to the wheel joint's child link: that link
        # reports contacts under the tyre link's name (the shipped URDF: the same link)
        for name, body in zip(self.robot.wheel_joint_names, self.robot.wheel_body_names, strict=True):
            self._link_names[by_name[name]] = body
        self._link_index = {name: j for j, name in self._link_names.items()}
        self._wheel_links = [self._link_index[n] for n in self.robot.wheel_body_names]

    def _configure_dynamics(self) -> None:
        c, rid = self.client, self.robot_id
        # Body-level settings in their own call: PyBullet's changeDynamics applies a call that
        # carries linearDamping, angularDamping or maxJointVelocity to the base, whatever link it
        # names (pybullet 3.2.7, measured: a link's lateralFriction then stays at its 0.5 default).
        p.changeDynamics(
            rid,
            -1,
            linearDamping=0.0,
            angularDamping=0.0,
            maxJointVelocity=MAX_JOINT_VELOCITY,
            physicsClientId=c,
        )
        for link in [-1, *range(p.getNumJoints(rid, physicsClientId=c))]:
            p.changeDynamics(
                rid,
                link,
                jointDamping=0.0,
                lateralFriction=1.0,
                rollingFriction=0.0,
                # a flat tyre's patch (RobotModel.tyre_pivot_arm): PyBullet combines the spinning
                # friction as s₀ f₁ + s₁ f₀, so w/4 on the tyre and 0 on the world give μ w/4
                spinningFriction=self.robot.tyre_pivot_arm if link in self._wheel_links else 0.0,
                physicsClientId=c,
            )
        p.setJointMotorControlArray(
            rid,
            self._joint_ids,
            p.VELOCITY_CONTROL,
            targetVelocities=[0.0] * len(self._joint_ids),
            forces=[0.0] * len(self._joint_ids),
            physicsClientId=c,
        )
        info = p.getDynamicsInfo(rid, -1, physicsClientId=c)
        self._base_inertial_pos = np.array(info[3])  # CoM in the pelvis frame
        self._base_inertial_orn = np.array(info[4])  # xyzw
        # pelvis origin in the CoM frame (constant)
        self._com_to_origin = p.invertTransform(self._base_inertial_pos, self._base_inertial_orn)
        self._invalidate_state()

    # ------------------------------------------------------------------ per-state caches
    def _invalidate_state(self) -> None:
        """Forget the queried state: called whenever the simulation state changes."""
        self._cached_base = None
        self._cached_joints = None
        self._cached_contacts = None

    def _joint_states(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions and velocities (12,) of the current state (queried once per state)."""
        if self._cached_joints is None:
            states = p.getJointStates(self.robot_id, self._joint_ids, physicsClientId=self.client)
            self._cached_joints = (np.array([s[0] for s in states]), np.array([s[1] for s in states]))
        return self._cached_joints

    def _contact_points(self) -> tuple:
        """``p.getContactPoints(bodyA=robot)`` of the current state (queried once per state)."""
        if self._cached_contacts is None:
            self._cached_contacts = p.getContactPoints(bodyA=self.robot_id, physicsClientId=self.client)
        return self._cached_contacts

    # ------------------------------------------------------------------ base pose conversions
    def _base_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Pelvis origin position, xyzw quaternion, origin linear velocity and ω, world frame
        (queried once per state; callers must not modify the arrays)."""
        if self._cached_base is None:
            c, rid = self.client, self.robot_id
            com_pos, com_orn = p.getBasePositionAndOrientation(rid, physicsClientId=c)
            inv_pos, inv_orn = self._com_to_origin
            pos, orn = p.multiplyTransforms(com_pos, com_orn, inv_pos, inv_orn)
            lin, ang = p.getBaseVelocity(rid, physicsClientId=c)
            # v_origin = v_com − ω × (p_com − p_origin)
            r0, r1, r2 = com_pos[0] - pos[0], com_pos[1] - pos[1], com_pos[2] - pos[2]
            w0, w1, w2 = ang
            lin_origin = (
                lin[0] - (w1 * r2 - w2 * r1),
                lin[1] - (w2 * r0 - w0 * r2),
                lin[2] - (w0 * r1 - w1 * r0),
            )
            self._cached_base = (np.array(pos), np.array(orn), np.array(lin_origin), np.array(ang))
        return self._cached_base

    # ------------------------------------------------------------------ protocol
    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        c, rid, robot = self.client, self.robot_id, self.robot
        q = np.asarray(q, float)
        v = np.zeros(robot.nv) if v is None else np.asarray(v, float)
        if q.shape != (robot.nq,) or v.shape != (robot.nv,):
            raise ValueError(f"reset needs q ({robot.nq},) and v ({robot.nv},)")
        quat = q[3:7] / np.linalg.norm(q[3:7])
        rotation = rotation_from_quat_xyzw(quat)
        com_pos, com_orn = p.multiplyTransforms(
            q[0:3], quat, self._base_inertial_pos, self._base_inertial_orn
        )
        p.resetBasePositionAndOrientation(rid, com_pos, com_orn, physicsClientId=c)
        omega_world = rotation @ v[3:6]
        lin_com = rotation @ v[0:3] + np.cross(omega_world, np.array(com_pos) - q[0:3])
        p.resetBaseVelocity(rid, lin_com.tolist(), omega_world.tolist(), physicsClientId=c)
        angles = robot.joint_positions(q)
        rates = v[robot.actuated_idx_v]
        for jid, angle, rate in zip(self._joint_ids, angles, rates, strict=True):
            p.resetJointState(rid, jid, float(angle), float(rate), physicsClientId=c)
        self._tau[:] = 0.0
        self._tau_command[:] = 0.0
        self._push = None
        self._time = 0.0
        self._noise.reset()
        p.performCollisionDetection(physicsClientId=c)
        self._invalidate_state()
        self._previous_velocity_world = rotation @ v[0:3]
        self._acc_world = np.zeros(3)

    def set_torques(self, tau: np.ndarray) -> None:
        tau = np.asarray(tau, float)
        if tau.shape != (self.robot.num_actuated,) or not all_finite(tau):
            raise ValueError(f"torques must be finite, shape ({self.robot.num_actuated},)")
        # = np.clip(tau, −τ_max, τ_max) for finite values, without np.clip's Python overhead
        limit = self.robot.effort_limit
        self._tau_command = np.minimum(np.maximum(tau, -limit), limit)

    def step(self, n: int = 1) -> None:
        c, rid, robot = self.client, self.robot_id, self.robot
        velocity_limit = robot.velocity_limit
        for _ in range(int(n)):
            joint_velocity = self._joint_states()[1]
            if at_speed_limit(joint_velocity, velocity_limit):
                self._tau = motor_torques(
                    self._tau_command, joint_velocity, robot.effort_limit, velocity_limit
                )
            else:  # no joint at its speed limit: motor_torques is the (already clamped) command
                self._tau = self._tau_command
            p.setJointMotorControlArray(
                rid, self._joint_ids, p.TORQUE_CONTROL, forces=self._tau.tolist(), physicsClientId=c
            )
            self._apply_push()
            v_before = self._previous_velocity_world
            p.stepSimulation(physicsClientId=c)
            self._invalidate_state()
            self._time += self.physics_dt
            velocity = self._base_state()[2]
            self._acc_world = (velocity - v_before) / self.physics_dt
            self._previous_velocity_world = velocity

    def read_sensors(self) -> SensorReadings:
        _, orn, _, ang = self._base_state()
        joint_position, joint_velocity = self._joint_states()
        acc_world = self._acc_world - GRAVITY_WORLD
        gyro, acc = world_to_base_pair(orn, ang, acc_world)
        # the noise model returns new arrays for every field: the cached ones are not copied
        return self._noise.readings(
            self._time,
            orn.tolist(),
            gyro,
            acc,
            joint_position,
            joint_velocity,
            self._tau,
        )

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray]:
        pos, orn, lin, ang = self._base_state()
        joint_position, joint_velocity = self._joint_states()
        q = self._pack_configuration(pos, orn, joint_position)
        v = np.empty(self.robot.nv)
        v[0:6] = world_to_base_floats(orn, lin, ang)
        v[self.robot.actuated_idx_v] = joint_velocity
        return q, v

    def contacts(self) -> list[Contact]:
        out = []
        for point in self._contact_points():
            other = self._world_label.get(point[2])
            if other is None:
                continue  # robot-robot (self-collision is off anyway)
            if point[8] > 0.0 and point[9] <= 0.0:
                # not touching: PyBullet also reports points up to its contact-breaking
                # threshold away (Upkie's ankle housing, 8 mm above the floor, counted as a fall)
                continue
            out.append(Contact(self._link_names[point[3]], other, np.array(point[5]), float(point[9])))
        return out

    def apply_external_force(self, body: str, force_world: np.ndarray, duration_s: float) -> None:
        if body not in self._link_index:
            raise ValueError(f"unknown robot body {body!r}; bodies: {sorted(self._link_index)}")
        self._push = (
            self._link_index[body],
            np.asarray(force_world, float).copy(),
            self._time + float(duration_s),
        )

    def view_matrix(self, view: str = "iso") -> tuple[float, ...]:
        """PyBullet's view matrix (16, column-major) of the :data:`CAMERA_VIEWS` entry ``view``
        (PyBullet's yaw is MuJoCo's azimuth − 90°: its yaw 0 looks along +y)."""
        pose = camera_view(view)
        target = pose.target_world(self._base_state()[0])
        return p.computeViewMatrixFromYawPitchRoll(
            target.tolist(),
            pose.distance_m,
            pose.azimuth_deg - 90.0,
            pose.elevation_deg,
            0.0,
            2,
            physicsClientId=self.client,
        )

    def render(self, width: int = 640, height: int = 480, view: str = "iso") -> np.ndarray:
        view_matrix = self.view_matrix(view)
        projection = p.computeProjectionMatrixFOV(
            45.0, width / height, 0.05, 50.0, physicsClientId=self.client
        )
        _, _, rgba, _, _ = p.getCameraImage(
            width, height, view_matrix, projection, renderer=p.ER_TINY_RENDERER, physicsClientId=self.client
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None  # type: ignore[assignment]

    # ------------------------------------------------------------------ extras
    def joint_ids(self) -> list[int]:
        """PyBullet joint indices of the actuated joints, in ``actuated_joint_names`` order."""
        return list(self._joint_ids)

    def wheel_contact_slip(self) -> np.ndarray:
        """(2,) [m/s] tangential speed of each wheel's material point at its ground contact.

        Rows (left, right); averaged over contact points; NaN when a wheel is not in contact.
        """
        points_of: list[list] = [[], []]
        wheel_links = self._wheel_links
        for point in self._contact_points():
            if point[3] in wheel_links and point[2] in self._world_label:
                points_of[wheel_links.index(point[3])].append(point)
        slip = [math.nan, math.nan]
        for k, link in enumerate(wheel_links):
            if not points_of[k]:
                continue
            state = p.getLinkState(self.robot_id, link, computeLinkVelocity=1, physicsClientId=self.client)
            (c0, c1, c2), (l0, l1, l2), (w0, w1, w2) = state[0], state[6], state[7]
            total = 0.0
            for point in points_of[k]:
                p0, p1, p2 = point[5]
                n0, n1, n2 = point[7]
                r0, r1, r2 = p0 - c0, p1 - c1, p2 - c2
                v0, v1, v2 = l0 + w1 * r2 - w2 * r1, l1 + w2 * r0 - w0 * r2, l2 + w0 * r1 - w1 * r0
                vn = n0 * v0 + n1 * v1 + n2 * v2
                t0, t1, t2 = v0 - n0 * vn, v1 - n1 * vn, v2 - n2 * vn
                total += math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            slip[k] = total / len(points_of[k])
        return np.array(slip)

    def ray_height(self, x: float, y: float, z_from: float = 5.0) -> float:
        """[m] height of the first world surface below (x, y, z_from); the robot is ignored."""
        z = z_from
        for _ in range(20):  # restart below every robot hit
            hit = p.rayTest([x, y, z], [x, y, -5.0], physicsClientId=self.client)[0]
            if hit[0] < 0:
                return float("nan")
            if hit[0] != self.robot_id:
                return float(hit[3][2])
            z = hit[3][2] - 1e-4
        return float("nan")

    # ------------------------------------------------------------------ internals
    def _apply_push(self) -> None:
        if self._push is None:
            return
        link, force, end = self._push
        if self._time >= end - 0.5 * self.physics_dt:  # robust to float round-off
            self._push = None
            return
        if link == -1:
            origin = self._base_state()[0]
        else:
            origin = np.array(p.getLinkState(self.robot_id, link, physicsClientId=self.client)[4])
        p.applyExternalForce(
            self.robot_id, link, force.tolist(), origin.tolist(), p.WORLD_FRAME, physicsClientId=self.client
        )
