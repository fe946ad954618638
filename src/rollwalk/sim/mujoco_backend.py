"""MuJoCo backend: the shipped URDF loaded with ``mujoco.MjSpec``, plus motors, IMU and terrain.

Conventions handled here (docs/architecture.md, "Conventions" and "Simulators"):

* MuJoCo free joint: ``qpos = [x, y, z, qw, qx, qy, qz]`` (wxyz), ``qvel = [v_world, ω_body]``
  (linear velocity of the pelvis origin in the **world** frame, angular in the **body** frame).
  Pinocchio: ``q`` base quaternion xyzw, ``v = [v_base, ω_base]`` both in the base frame.
* Wheel joints: a MuJoCo hinge angle (unwrapped); Pinocchio stores ``(cos θ, sin θ)``.

What the URDF importer does: the root link ``pelvis`` is a child of the world without a joint,
so it is fused into the world body unless a free joint is added (done here); visual geoms are
discarded (``discardvisual``: the collision geoms are drawn); the URDF inertias are kept as given
(diagonalised into ``body_iquat``). Joint damping, friction loss and armature stay zero, so the
mass matrix equals Pinocchio's (``tests/robot/test_model_agreement.py``).

Motors: the commanded torque is clamped at the URDF effort limit, and a joint at its URDF
velocity limit gets no torque that would drive it faster (``rollwalk.sim.motor_torques``); the
reported ``joint_torque`` is what was applied in the last step.

Stepping uses ``mj_step2`` then ``mj_step1`` so that, between steps, every position- and
velocity-dependent quantity (sensors, contact list, body poses) belongs to the current state; the
accelerometer reports the acceleration of the last step, and :meth:`MujocoBackend.contacts` solves
the contact forces of the current state on demand (once per state, ~6 µs).

Collisions: robot geoms (contype 1, conaffinity 0) touch only world geoms (contype 0,
conaffinity 1), never each other. World geoms are named ``floor`` (``floor_<k>`` slabs around a
trench), ``terrain`` (heightfield), ``trench_<k>`` and the boxes' names; contacts report the
:data:`~rollwalk.sim.terrain.GROUND_NAMES` label or the box name.
"""

from __future__ import annotations

import mujoco  # rollwalk.sim, imported first as the parent package, defaults MUJOCO_GL to egl
import numpy as np

from rollwalk.constants import GRAVITY
from rollwalk.errors import DependencyError
from rollwalk.robot.model import RobotModel
from rollwalk.rotations import rotation_from_quat_xyzw
from rollwalk.sim import (
    ConfigurationPacker,
    SensorNoiseModel,
    all_finite,
    at_speed_limit,
    motor_torques,
)
from rollwalk.sim.backend import Contact, SensorReadings, SimConfig, camera_view, resolve_setup
from rollwalk.sim.mismatch import mismatched_urdf
from rollwalk.sim.terrain import GROUND_NAMES, Terrain

#: Contact model (the world geoms' values win through ``priority``). Elliptic friction cones with
#: impratio 10 make friction close to hard Coulomb: accelerating at 3 m/s² to 4.5 m/s, the wheels
#: creep < 0.001 m/s at the contact (0.002 m/s with impratio 1). condim 3: no torsional friction,
#: a 4 cm wide wheel pivots nearly freely when turning. solref (5 ms, critical damping) is stiff:
#: a standing wheel sinks ~0.05 mm; MuJoCo raises the time constant to 2 physics steps if needed.
CONTACT_SOLREF = (0.005, 1.0)
CONTACT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
IMPRATIO = 10.0

FLOOR_RGBA = [0.45, 0.5, 0.45, 1.0]
TYRE_GEOM_TYPES = (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_SPHERE)
TERRAIN_RGBA = [0.55, 0.5, 0.4, 1.0]
ROBOT_GEOM_GROUP, WORLD_GEOM_GROUP = 1, 0  # visual groups (both drawn by default)
ROBOT_GEOM_CONTYPE, ROBOT_GEOM_CONAFFINITY = 1, 0  # robot geoms never collide with each other
WORLD_GEOM_CONTYPE, WORLD_GEOM_CONAFFINITY = 0, 1  # ... nor world geoms with world geoms


_XBODY = mujoco.mjtObj.mjOBJ_XBODY  # an enum attribute looked up once, not at every referee tick


class MujocoBackend:
    """The robot on a :class:`~rollwalk.sim.terrain.Terrain` in MuJoCo (implements ``SimBackend``).

    Extras beyond the protocol: :attr:`mj_model`, :attr:`mj_data` (for tests and tools),
    :meth:`wheel_contact_slip`, :meth:`referee_contacts`, :meth:`mass_matrix_pinocchio`,
    :meth:`gravity_pinocchio`, :meth:`ray_height`.
    """

    def __init__(
        self, robot: RobotModel, terrain: Terrain | None = None, config: SimConfig | None = None
    ) -> None:
        self.robot = robot
        self.terrain, self.config, self.physics_dt, self._friction = resolve_setup(terrain, config)
        self.mj_model = self._build_model()
        self.mj_data = mujoco.MjData(self.mj_model)
        self._index_model()
        self._noise = SensorNoiseModel(self.config.noise)
        self._pack_configuration = ConfigurationPacker(robot)
        self._tau_command = np.zeros(robot.num_actuated)  # [N m] clamped at the effort limits
        self._tau = np.zeros(robot.num_actuated)  # [N m] applied in the last step (speed limit too)
        self._push: tuple[int, np.ndarray, float] | None = None  # (body id, force, end time)
        self._forces_time = -1.0  # [s] time of the state whose contact forces are solved
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self.reset(robot.nominal_configuration())

    # ------------------------------------------------------------------ building
    def _build_model(self) -> mujoco.MjModel:
        robot, terrain = self.robot, self.terrain
        spec = mujoco.MjSpec.from_file(
            str(mismatched_urdf(robot.urdf_path, self.config.mismatch, robot.base_frame_name))
        )
        # The URDF parser already dropped the visual geoms; keep what we add (sky, floor texture).
        spec.compiler.discardvisual = False
        spec.option.timestep = self.physics_dt
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = IMPRATIO
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
        spec.option.gravity = [0.0, 0.0, -GRAVITY]
        spec.visual.global_.offwidth, spec.visual.global_.offheight = (
            int(v) for v in self.config.render_size
        )

        pelvis = spec.body(robot.base_frame_name)
        if pelvis is None:
            raise ValueError(f"URDF has no link {robot.base_frame_name!r}")
        pelvis.add_freejoint(name="floating_base")
        pelvis.add_site(name="imu", pos=[0.0, 0.0, 0.0])  # IMU at the pelvis origin, same axes

        for geom in spec.geoms:  # only the robot's geoms exist so far
            geom.contype, geom.conaffinity = ROBOT_GEOM_CONTYPE, ROBOT_GEOM_CONAFFINITY
            geom.group = ROBOT_GEOM_GROUP
            geom.condim = 3
            geom.friction = [self._friction, 0.0, 0.0]
            geom.solref, geom.solimp = CONTACT_SOLREF, CONTACT_SOLIMP
            geom.rgba = (  # tyres (cylinders, round tyres' spheres) blue
                [0.2, 0.4, 0.8, 1.0] if geom.type in TYRE_GEOM_TYPES else [0.7, 0.7, 0.75, 1.0]
            )

        for name, effort in zip(robot.actuated_joint_names, robot.effort_limit, strict=True):
            joint = spec.joint(name)
            joint.damping = [0.0, 0.0, 0.0]  # MuJoCo 4: damping is a 3-vector
            joint.armature, joint.frictionloss = 0.0, 0.0
            act = spec.add_actuator(name=name, target=name)
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.gaintype, act.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_NONE
            act.gainprm[0] = 1.0
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-float(effort), float(effort)]

        for sensor_type, name in (
            (mujoco.mjtSensor.mjSENS_FRAMEQUAT, "imu_quat"),
            (mujoco.mjtSensor.mjSENS_GYRO, "imu_gyro"),
            (mujoco.mjtSensor.mjSENS_ACCELEROMETER, "imu_acc"),
        ):
            spec.add_sensor(name=name, type=sensor_type, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")

        self._add_visuals(spec)
        self._add_terrain(spec, terrain)
        if robot.tyre_pivot_arm > 0.0:
            self._add_tyre_patches(spec)
        spec.worldbody.add_light(
            name="sun", pos=[0, 0, 6], dir=[0.2, 0.3, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        )
        return spec.compile()

    def _world_geom(self, spec: mujoco.MjSpec, name: str, friction: float | None = None) -> mujoco.MjsGeom:
        geom = spec.worldbody.add_geom(name=name)
        geom.contype, geom.conaffinity = WORLD_GEOM_CONTYPE, WORLD_GEOM_CONAFFINITY
        geom.group = WORLD_GEOM_GROUP
        geom.priority = 1  # the world geom's friction and condim win in every robot contact
        geom.condim = 3
        geom.friction = [self._friction if friction is None else friction, 0.0, 0.0]
        geom.solref, geom.solimp = CONTACT_SOLREF, CONTACT_SOLIMP
        return geom

    @staticmethod
    def _add_visuals(spec: mujoco.MjSpec) -> None:
        """Sky and a checkered floor material, so that motion is visible in videos
        (visual only: no effect on the physics)."""
        spec.add_texture(
            name="sky",
            type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
            width=512,
            height=3072,
            rgb1=[0.62, 0.76, 0.9],
            rgb2=[0.12, 0.16, 0.24],
        )
        spec.add_texture(
            name="checker",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            width=512,
            height=512,
            rgb1=[0.47, 0.52, 0.47],
            rgb2=[0.38, 0.43, 0.38],
        )
        material = spec.add_material(name="floor_checker")
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "checker"
        material.texrepeat = [1.0, 1.0]  # the 2 × 2 checker repeats every metre: 0.5 m squares
        material.texuniform = True

    def _add_terrain(self, spec: mujoco.MjSpec, terrain: Terrain) -> None:
        self._geom_labels: dict[str, str] = {}
        slabs = terrain.floor_slabs()
        if not slabs:
            floor = self._world_geom(spec, "floor")
            floor.type = mujoco.mjtGeom.mjGEOM_PLANE
            floor.size = [terrain.floor_half_extent, terrain.floor_half_extent, 0.1]
            # under a heightfield the plane shares its colour: their flat parts coincide at z = 0
            floor.rgba = TERRAIN_RGBA if terrain.heightfield is not None else FLOOR_RGBA
            if terrain.heightfield is None:
                floor.material, floor.rgba = "floor_checker", [1.0, 1.0, 1.0, 1.0]
            self._geom_labels["floor"] = "floor"
        for k, slab in enumerate(slabs):
            geom = self._world_geom(spec, f"{slab.name}_{k}")
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.pos = list(slab.centre_world)
            geom.size = [0.5 * s for s in slab.size]
            geom.rgba = FLOOR_RGBA if slab.name == "floor" else [0.35, 0.3, 0.25, 1.0]
            self._geom_labels[geom.name] = slab.name
        hf = terrain.heightfield
        if hf is not None:
            top = hf.max_height
            hfield = spec.add_hfield(name="terrain")
            hfield.nrow, hfield.ncol = hf.nrow, hf.ncol  # rows along y, columns along x
            hfield.size = [0.5 * hf.size_x, 0.5 * hf.size_y, top, 0.1]
            hfield.userdata = (hf.heights / top).ravel().tolist()  # normalised elevation in [0, 1]
            geom = self._world_geom(spec, "terrain")
            geom.type = mujoco.mjtGeom.mjGEOM_HFIELD
            geom.hfieldname = "terrain"
            geom.pos = [hf.centre_xy[0], hf.centre_xy[1], 0.0]
            geom.rgba = TERRAIN_RGBA
            self._geom_labels["terrain"] = "terrain"
        for box in terrain.boxes:
            geom = self._world_geom(spec, box.name, box.friction)
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.pos = list(box.centre_world)
            geom.quat = [np.cos(0.5 * box.yaw), 0.0, 0.0, np.sin(0.5 * box.yaw)]
            geom.size = [0.5 * s for s in box.size]
            geom.rgba = [0.8, 0.35, 0.2, 1.0]
            self._geom_labels[box.name] = box.name

    def _add_tyre_patches(self, spec: mujoco.MjSpec) -> None:
        """A flat tyre's contact patch (``RobotModel.tyre_pivot_arm``): each tyre sphere meets each
        world geom through an explicit contact pair of condim 4 whose torsional friction is
        ``μ·tyre_pivot_arm`` (μ: that world geom's sliding friction; the elliptic cone then
        shares one friction ellipsoid between the pivot moment and the tangential force, as a
        distributed patch does), and not through the contype/conaffinity filter."""
        arm = self.robot.tyre_pivot_arm
        world = list(spec.worldbody.geoms)
        for k, body_name in enumerate(self.robot.wheel_body_names):
            tyres = [g for g in spec.body(body_name).geoms if g.type == mujoco.mjtGeom.mjGEOM_SPHERE]
            if len(tyres) != 1:
                raise ValueError(
                    f"a tyre patch needs one collision sphere on body {body_name!r}, found {len(tyres)}"
                )
            tyre = tyres[0]
            tyre.name = tyre.name or f"tyre_{k}"
            tyre.contype = 0  # the pairs below are its only contacts
            for geom in world:
                mu = float(geom.friction[0])
                spec.add_pair(
                    geomname1=tyre.name,
                    geomname2=geom.name,
                    condim=4,
                    friction=[mu, mu, mu * arm, 0.0, 0.0],
                    solref=CONTACT_SOLREF,
                    solimp=CONTACT_SOLIMP,
                )

    def _index_model(self) -> None:
        m = self.mj_model
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.robot.actuated_joint_names]
        self._qadr = np.array([m.jnt_qposadr[j] for j in jid])
        self._vadr = np.array([m.jnt_dofadr[j] for j in jid])
        # the sensors' reads of the joints: a slice (a view, cheaper than a gather) when the
        # addresses are consecutive (the readings copy them into their own buffer)
        self._qpos_read, self._qvel_read = (
            slice(int(a[0]), int(a[0]) + a.size) if np.array_equal(a, a[0] + np.arange(a.size)) else a
            for a in (self._qadr, self._vadr)
        )
        self._pelvis_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, self.robot.base_frame_name)
        self._sensor_adr = {
            n: m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, n)]
            for n in ("imu_quat", "imu_gyro", "imu_acc")
        }
        self._body_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(m.nbody)]
        self._world_label = {}
        for g in range(m.ngeom):
            if m.geom_bodyid[g] == 0:
                self._world_label[g] = self._geom_labels.get(
                    mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g), "world"
                )
        self._wheel_body_ids = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in self.robot.wheel_body_names
        ]
        # read paths: sensor addresses as ints, and qpos → Pinocchio q gathers
        self._quat_adr = int(self._sensor_adr["imu_quat"])
        self._gyro_adr = int(self._sensor_adr["imu_gyro"])
        self._acc_adr = int(self._sensor_adr["imu_acc"])
        robot = self.robot
        revolute = [(k, j.idx_q) for k, j in enumerate(robot.joints) if j.nq == 1]
        continuous = [(k, j.idx_q) for k, j in enumerate(robot.joints) if j.nq == 2]
        # q[0:3] = qpos[0:3] and the revolute joints in one gather; the quaternion and the
        # continuous joints' (cos, sin) are computed
        self._q_direct_dst = np.array([0, 1, 2] + [iq for _, iq in revolute])
        self._q_direct_src = np.array([0, 1, 2] + [int(self._qadr[k]) for k, _ in revolute])
        self._q_continuous_src = np.array([int(self._qadr[k]) for k, _ in continuous])
        self._q_continuous_cos = np.array([iq for _, iq in continuous])
        self._actuated_idx_v = np.asarray(robot.actuated_idx_v)
        self._nq, self._nv = robot.nq, robot.nv
        from rollwalk.sim import kernels  # numba code, compiled or loaded here

        self._ground_truth = kernels.mujoco_ground_truth
        self._ground_truth_indices = tuple(
            np.asarray(a, dtype=np.int64)
            for a in (
                self._q_direct_src,
                self._q_direct_dst,
                self._q_continuous_src,
                self._q_continuous_cos,
                self._vadr,
                self._actuated_idx_v,
            )
        )
        self.ground_truth()  # compile (or load from the cache) now, not in the first tick
        # geom id → index of its wheel in wheel_body_names (−1: not a wheel), for wheel_contact_slip
        wheel_of_body = {bid: k for k, bid in enumerate(self._wheel_body_ids)}
        self._wheel_of_geom = [wheel_of_body.get(int(b), -1) for b in m.geom_bodyid]
        self._wheel_of_geom_array = np.array(self._wheel_of_geom, dtype=np.int64)
        self._wheel_twists = np.zeros((2, 6))
        self._wheel_origins = np.zeros((2, 3))
        self._negative_effort_limit = -robot.effort_limit
        self._geom_body = [int(b) for b in m.geom_bodyid]  # plain ints for contacts()
        # for referee_contacts: each geom's body, and whether a world geom is ground
        self._geom_body_array = np.array(self._geom_body, dtype=np.int64)
        self._world_is_ground = np.array(
            [self._world_label.get(g) in GROUND_NAMES for g in range(m.ngeom)], dtype=np.bool_
        )
        self._referee_contacts = kernels.referee_contacts
        index = np.zeros(2, np.int32)  # compile (or load) it now, for the C-ordered copies it gets
        self._referee_contacts(
            index, index, self._wheel_of_geom_array, np.zeros((2, 3)), np.zeros((2, 9)), self._wheel_twists,
            self._wheel_origins, True, index, np.zeros(2), self._geom_body_array, self._world_is_ground, 1.0,
            np.zeros(2, dtype=np.bool_), np.zeros(2),
        )  # fmt: skip

    # ------------------------------------------------------------------ conversions
    def qpos_from_pinocchio(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo ``qpos`` (nq_mj,) from Pinocchio ``q`` (xyzw quaternion, wheels as cos/sin)."""
        q = np.asarray(q, float)
        qpos = np.zeros(self.mj_model.nq)
        qpos[0:3] = q[0:3]
        quat = q[3:7] / np.linalg.norm(q[3:7])
        qpos[3:7] = [quat[3], quat[0], quat[1], quat[2]]  # xyzw -> wxyz
        qpos[self._qadr] = self.robot.joint_positions(q)
        return qpos

    def qvel_from_pinocchio(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """MuJoCo ``qvel`` from Pinocchio ``v``: base linear velocity rotated to the world frame."""
        rotation = rotation_from_quat_xyzw(q[3:7])
        qvel = np.zeros(self.mj_model.nv)
        qvel[0:3] = rotation @ v[0:3]
        qvel[3:6] = v[3:6]
        qvel[self._vadr] = v[self.robot.actuated_idx_v]
        return qvel

    def velocity_transform(self) -> np.ndarray:
        """T (nv, nv) with ``qvel_mujoco = T v_pinocchio`` at the current state."""
        quat_wxyz = self.mj_data.qpos[3:7]
        rotation = rotation_from_quat_xyzw(np.r_[quat_wxyz[1:], quat_wxyz[0]])
        transform = np.zeros((self.mj_model.nv, self.robot.nv))
        transform[0:3, 0:3] = rotation
        transform[3:6, 3:6] = np.eye(3)
        transform[self._vadr, self.robot.actuated_idx_v] = 1.0
        return transform

    # ------------------------------------------------------------------ protocol
    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Put the robot at Pinocchio ``q`` (nq,) and ``v`` (nv,); time and pushes reset."""
        q = np.asarray(q, float)
        v = np.zeros(self.robot.nv) if v is None else np.asarray(v, float)
        if q.shape != (self.robot.nq,) or v.shape != (self.robot.nv,):
            raise ValueError(f"reset needs q ({self.robot.nq},) and v ({self.robot.nv},)")
        mujoco.mj_resetData(self.mj_model, self.mj_data)
        self.mj_data.qpos[:] = self.qpos_from_pinocchio(q)
        self.mj_data.qvel[:] = self.qvel_from_pinocchio(q, v)
        self._tau[:] = 0.0
        self._tau_command[:] = 0.0
        self.mj_data.ctrl[:] = 0.0
        self._push = None
        self._noise.reset()
        mujoco.mj_forward(self.mj_model, self.mj_data)
        self._forces_time = self.mj_data.time  # mj_forward solved the contact forces

    def set_torques(self, tau: np.ndarray) -> None:
        tau = np.asarray(tau, float)
        if tau.shape != (self.robot.num_actuated,) or not all_finite(tau):
            raise ValueError(f"torques must be finite, shape ({self.robot.num_actuated},)")
        # = np.clip(tau, −τ_max, τ_max) for finite values, without np.clip's Python overhead
        self._tau_command = np.minimum(np.maximum(tau, self._negative_effort_limit), self.robot.effort_limit)

    def step(self, n: int = 1) -> None:
        m, d = self.mj_model, self.mj_data
        robot = self.robot
        velocity_limit = robot.velocity_limit
        for _ in range(int(n)):
            joint_velocity = d.qvel[self._vadr]
            if at_speed_limit(joint_velocity, velocity_limit):
                self._tau = motor_torques(
                    self._tau_command, joint_velocity, robot.effort_limit, velocity_limit
                )
            else:  # no joint at its speed limit: motor_torques is the (already clamped) command
                self._tau = self._tau_command
            d.ctrl[:] = self._tau
            self._apply_push()
            mujoco.mj_step2(m, d)
            mujoco.mj_step1(m, d)

    def read_sensors(self) -> SensorReadings:
        d = self.mj_data
        sensordata = d.sensordata
        qa, ga, aa = self._quat_adr, self._gyro_adr, self._acc_adr
        w, x, y, z = sensordata[qa : qa + 4].tolist()
        # views and fresh gathers: the noise model returns new arrays for every field
        return self._noise.readings(
            float(d.time),
            (x, y, z, w),
            sensordata[ga : ga + 3],
            sensordata[aa : aa + 3],
            d.qpos[self._qpos_read],  # views or gathers: the readings copy them
            d.qvel[self._qvel_read],
            self._tau,
        )

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.mj_data
        try:  # one compiled call (rollwalk.sim.kernels): the same floats as the NumPy version
            return self._ground_truth(d.qpos, d.qvel, self._nq, self._nv, *self._ground_truth_indices)
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            from rollwalk.interrupts import reraise_interrupt

            reraise_interrupt(error)

    def contacts(self) -> list[Contact]:
        d = self.mj_data
        ncon = d.ncon
        if ncon == 0:
            return []
        self._update_constraint_forces()
        contact = d.contact
        geom1, geom2 = contact.geom1.tolist(), contact.geom2.tolist()  # (ncon,)
        body = self._geom_body
        # with elliptic cones the first constraint row of a contact is its normal force
        address = contact.efc_address.tolist()
        efc_force = d.efc_force
        positions = contact.pos.copy()  # one copy; each Contact gets its own row
        names, labels = self._body_names, self._world_label
        out: list[Contact] = []
        for i in range(ncon):
            g1, g2 = geom1[i], geom2[i]
            b1, b2 = body[g1], body[g2]
            if (b1 == 0) == (b2 == 0):
                continue  # robot-world pairs only
            a = address[i]
            normal = float(efc_force[a]) if a >= 0 else 0.0
            if b1 == 0:
                out.append(Contact(names[b2], labels[g1], positions[i], normal))
            else:
                out.append(Contact(names[b1], labels[g2], positions[i], normal))
        return out

    def apply_external_force(self, body: str, force_world: np.ndarray, duration_s: float) -> None:
        bid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid <= 0:
            raise ValueError(f"unknown robot body {body!r}; bodies: {self._body_names[1:]}")
        self._clear_push()
        self._push = (bid, np.asarray(force_world, float).copy(), self.mj_data.time + float(duration_s))

    def render(self, width: int = 640, height: int = 480, view: str = "iso") -> np.ndarray:
        pose = camera_view(view)
        key = (int(width), int(height))
        if key not in self._renderers:
            try:
                self._renderers[key] = mujoco.Renderer(self.mj_model, height=key[1], width=key[0])
            except Exception as exc:  # no GL context (MUJOCO_GL=egl|osmesa|glfw)
                raise DependencyError(
                    f"MuJoCo offscreen rendering failed ({exc}); set MUJOCO_GL=egl (GPU/EGL) or "
                    "osmesa (install libosmesa6 and PyOpenGL) before importing mujoco"
                ) from exc
        renderer = self._renderers[key]
        camera = mujoco.MjvCamera()
        # a free camera placed at the pelvis each frame: a tracking camera would look at the
        # pelvis subtree's CoM instead (MuJoCo overwrites lookat), and PyBullet has no such camera
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.distance, camera.azimuth, camera.elevation = (
            pose.distance_m,
            pose.azimuth_deg,
            pose.elevation_deg,
        )
        camera.lookat[:] = pose.target_world(self.mj_data.xpos[self._pelvis_id])
        renderer.update_scene(self.mj_data, camera=camera)
        return renderer.render().copy()

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    # ------------------------------------------------------------------ extras
    def wheel_contact_slip(self) -> np.ndarray:
        """(2,) [m/s] tangential speed of each wheel's material point at its ground contact.

        Rows (left, right); averaged over a wheel's contact points; NaN when not in contact.
        Zero means rolling without slipping (the static ground does not move).
        """
        return self._read_contacts(None)[3]

    def referee_contacts(self, wheel_force_min: float) -> tuple[np.ndarray, bool, bool, np.ndarray]:
        """What the referee reads at its rate, in one compiled call on MuJoCo's contact arrays
        (:func:`rollwalk.sim.kernels.referee_contacts`), without building the :meth:`contacts`
        list: :meth:`rollwalk.referee.Referee.classify_contacts` of :meth:`contacts` with the
        wheels' contact threshold ``wheel_force_min`` [N] (wheels on the ground (2,), a
        non-wheel body on the ground, anything on an obstacle; the referee documents it), and
        :meth:`wheel_contact_slip`. The same answers as those methods on the same state
        (tests/sim/test_sim_backends.py)."""
        return self._read_contacts(float(wheel_force_min))

    def _read_contacts(self, wheel_force_min: float | None) -> tuple[np.ndarray, bool, bool, np.ndarray]:
        """:meth:`referee_contacts`; ``wheel_force_min`` None: the slip alone (no contact forces
        solved, the classification's answers False)."""
        m, d = self.mj_model, self.mj_data
        wheels = np.zeros(2, dtype=np.bool_)
        if d.ncon == 0:
            return wheels, False, False, np.full(2, np.nan)
        slip = np.empty(2)  # the kernel writes both entries (NaN for a wheel without contact)
        classify = wheel_force_min is not None
        if classify:
            self._update_constraint_forces()
        contact = d.contact
        # each wheel body's twist [ω, v] at its frame origin, world axes: the velocity of its
        # material point at p is v + ω × (p − x_body), what mj_jac(p) q̇ gives
        twist, origin = self._wheel_twists, self._wheel_origins
        xbody = _XBODY
        for k, bid in enumerate(self._wheel_body_ids):
            mujoco.mj_objectVelocity(m, d, xbody, bid, twist[k], 0)
            origin[k] = d.xpos[bid]
        # the loops over the contacts as one compiled call (rollwalk.sim.kernels), the same
        # floats as in Python. MuJoCo's contact fields are strided views (C-ordered with one
        # contact): C-ordered copies, so that the kernel is compiled once (a first run after an
        # install compiled it twice, once per layout), for ≈ 2 µs of copies a call
        c = np.ascontiguousarray
        try:
            non_wheel, obstacle = self._referee_contacts(
                c(contact.geom1), c(contact.geom2), self._wheel_of_geom_array, c(contact.pos),
                c(contact.frame), twist, origin, classify, c(contact.efc_address), d.efc_force,
                self._geom_body_array, self._world_is_ground, wheel_force_min if classify else 0.0,
                wheels, slip,
            )  # fmt: skip
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            from rollwalk.interrupts import reraise_interrupt

            reraise_interrupt(error)
        return wheels, bool(non_wheel), bool(obstacle), slip

    def mass_matrix_pinocchio(self) -> np.ndarray:
        """Joint-space inertia (nv, nv) at the current state, in Pinocchio's velocity coordinates."""
        full = np.zeros((self.mj_model.nv, self.mj_model.nv))
        mujoco.mj_fullM(self.mj_model, self.mj_data, full)  # MuJoCo 4 signature
        transform = self.velocity_transform()
        return transform.T @ full @ transform

    def gravity_pinocchio(self) -> np.ndarray:
        """Generalized gravity (nv,) at the current configuration, Pinocchio coordinates (v = 0)."""
        qvel = self.mj_data.qvel.copy()
        self.mj_data.qvel[:] = 0.0
        mujoco.mj_forward(self.mj_model, self.mj_data)
        bias = self.mj_data.qfrc_bias.copy()
        self.mj_data.qvel[:] = qvel
        mujoco.mj_forward(self.mj_model, self.mj_data)
        return self.velocity_transform().T @ bias

    def ray_height(self, x: float, y: float, z_from: float = 5.0) -> float:
        """[m] height of the first world surface below (x, y, z_from); the robot is ignored."""
        geomid = np.zeros(1, dtype=np.int32)
        groups = np.zeros(6, dtype=np.uint8)
        groups[WORLD_GEOM_GROUP] = 1
        dist = mujoco.mj_ray(
            self.mj_model,
            self.mj_data,
            np.array([x, y, z_from], float),
            np.array([0.0, 0.0, -1.0]),
            groups,
            1,
            -1,
            geomid,
        )
        return z_from - dist if dist >= 0 else float("nan")

    # ------------------------------------------------------------------ internals
    def _update_constraint_forces(self) -> None:
        """Solve the contact forces of the current state, once per state.

        After ``mj_step1`` the contact list belongs to the current state but ``efc_force`` still
        holds the previous step's solution (other rows, other order): run the acceleration stage
        (no integration, sensors untouched) so that ``mj_contactForce`` is consistent.
        """
        if self._forces_time != self.mj_data.time:
            mujoco.mj_forwardSkip(self.mj_model, self.mj_data, mujoco.mjtStage.mjSTAGE_VEL, 1)
            self._forces_time = self.mj_data.time

    def _apply_push(self) -> None:
        if self._push is None:
            return
        bid, force, end = self._push
        if self.mj_data.time >= end - 0.5 * self.physics_dt:  # robust to float round-off
            self._clear_push()
            return
        # xfrc_applied acts at the body's CoM: add the moment that moves it to the body origin.
        lever = self.mj_data.xpos[bid] - self.mj_data.xipos[bid]
        self.mj_data.xfrc_applied[bid, 0:3] = force
        self.mj_data.xfrc_applied[bid, 3:6] = np.cross(lever, force)

    def _clear_push(self) -> None:
        if self._push is not None:
            self.mj_data.xfrc_applied[self._push[0]] = 0.0
        self._push = None
