"""Per-tick kinematics and dynamics for the whole-body controller, computed once.

:class:`Configuration` owns a ``pin.Data`` and preallocated arrays; :meth:`Configuration.update`
refreshes them from ``(q, v)`` with one ``pin.computeAllTerms`` pass (plus one forward pass for the
CoM drift). Tasks and constraints are pure functions of a :class:`Configuration`.

Notation (paper Section IV, all vectors in the world frame ``I``, Jacobians LOCAL_WORLD_ALIGNED):

* ``M`` (nv, nv) mass matrix, ``h`` (nv,) nonlinear effects (Coriolis, centrifugal, gravity), eq. (13).
* ``W`` wheel centre (origin of the wheel body frame, on the spin axis), ``ŷ_W`` wheel axis.
* ``C`` contact point, ``r_WC = r · r̂_WC`` with ``r̂_WC = ŷ_W × (ŷ_W × ẑ_I)`` normalised (points
  down from ``W`` for an upright wheel on flat ground).
* ``J_C = J_W,lin − [r_WC]ₓ J_W,ang`` (3, nv): Jacobian of the wheel-body material point at ``C``,
  the Jacobian through which the contact force acts (``J_Cᵀ f``) and whose velocity the rolling
  constraint sets to zero, eq. (17).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rollwalk.interrupts import reraise_interrupt
from rollwalk.robot.model import RobotModel

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_frame_jacobian = pin.getFrameJacobian  # bound once: the per-wheel loop runs every tick
_frame_acceleration = pin.getFrameClassicalAcceleration
_Z_WORLD = np.array([0.0, 0.0, 1.0])
# what Configuration._views_of_data compares between its kernel and Pinocchio's frame calls
_FRAME_TERMS = (
    "wheel_pose",
    "wheel_jacobian",
    "wheel_drift",
    "wheel_twist",
    "_contact_buffer",
    "contact_jacobian",
)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` for 3-vectors (np.cross costs ~15 µs per call, this ~1 µs)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def skew(x: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[x]ₓ`` (3, 3) with ``[x]ₓ y = x × y``."""
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


class Configuration:
    """Everything the WBC needs about the robot at one instant, computed once per tick.

    Attributes (refreshed by :meth:`update`; arrays are owned and overwritten in place, so copy
    them if you keep them across ticks; several are views of one packed buffer — the CoM rows,
    the wheel placements and twists, the contact terms — so that a tick fills them with a few
    NumPy calls instead of one per 3-vector; ``M``, ``h`` and ``com_jacobian`` are views of
    ``data`` (the ``pin.Data`` this object owns; copies with Pinocchio versions that fill only
    M's upper triangle), so a Pinocchio algorithm run on ``data`` overwrites them too):

    * ``q`` (nq,), ``v`` (nv,): the state, Pinocchio conventions.
    * ``M`` (nv, nv), ``h`` (nv,): eq. (13).
    * ``com_position`` (3,) [m], ``com_velocity`` (3,) [m/s], ``com_jacobian`` (3, nv),
      ``com_drift`` (3,) [m/s²] = J̇_com q̇.
    * ``base_rotation`` (3, 3) base-to-world, ``base_angular_velocity`` (3,) [rad/s] (world),
      ``base_angular_jacobian`` (3, nv), ``base_angular_drift`` (3,).
    * per wheel ``i`` (``num_wheels`` rows in ``RobotModel.wheel_frame_names`` order: left,
      right): ``wheel_position[i]`` (3,) W [m],
      ``wheel_velocity[i]`` (3,) [m/s], ``wheel_jacobian[i]`` (6, nv) [lin; ang],
      ``wheel_drift[i]`` (6,) classical acceleration of W at q̈ = 0 [lin; ang],
      ``wheel_axis[i]`` ŷ_W (3,), ``wheel_angular_velocity[i]`` (3,),
      ``contact_offset[i]`` r_WC (3,) [m], ``contact_offset_rate[i]`` ṙ_WC (3,) [m/s],
      ``contact_jacobian[i]`` J_C (3, nv), ``contact_drift[i]`` (3,) [m/s²] (see
      :meth:`_update_contacts`), ``wheel_joint_velocity[i]`` q̇_W [rad/s].
    """

    def __init__(self, robot: RobotModel, ground_normal: np.ndarray | None = None) -> None:
        self.robot = robot
        self.model = robot.pin_model
        self.data = self.model.createData()
        nv = self.model.nv
        self.nv = nv
        self.ground_normal = _Z_WORLD.copy() if ground_normal is None else np.asarray(ground_normal, float)
        self._zero_v = np.zeros(nv)
        self.q = np.zeros(self.model.nq)
        self.v = np.zeros(nv)
        self.M = np.zeros((nv, nv))
        self.h = np.zeros(nv)
        # com position, velocity, drift: rows of one buffer, filled by one assignment
        self._com_buffer = np.zeros((3, 3))
        self.com_state = self._com_buffer  # (3, 3) rows position, velocity, drift (one buffer)
        self.com_position, self.com_velocity, self.com_drift = self._com_buffer
        self.com_jacobian = np.zeros((3, nv))
        self.base_rotation = np.eye(3)
        self.base_angular_velocity = np.zeros(3)
        self.base_angular_jacobian = np.zeros((3, nv))
        self.base_angular_drift = np.zeros(3)
        self.wheel_frame_ids = robot.wheel_frame_ids
        self._wheel_frames = tuple(enumerate(self.wheel_frame_ids))  # (row, frame id)
        self.num_wheels = nw = robot.num_wheels
        self.wheel_idx_v = np.array([robot.actuated_idx_v[k] for k in robot.wheel_joint_indices])
        # wheel placements (N, 4, 4) homogeneous: position and axis are views of them
        self._wheel_pose = np.zeros((nw, 4, 4))
        self.wheel_pose = self._wheel_pose  # (N, 4, 4) world placements
        self.wheel_position = self._wheel_pose[:, 0:3, 3]
        self.wheel_axis = self._wheel_pose[:, 0:3, 1]
        self.wheel_jacobian = np.zeros((nw, 6, nv))
        self.wheel_drift = np.zeros((nw, 6))
        self._wheel_twist = np.zeros((nw, 6))
        self.wheel_twist = self._wheel_twist  # (N, 6) [linear; angular] velocity of W
        self.wheel_velocity = self._wheel_twist[:, 0:3]
        self.wheel_angular_velocity = self._wheel_twist[:, 3:6]
        self.wheel_joint_velocity = np.zeros(nw)
        # contact offset, offset rate, drift, position (each (N, 3)): one buffer, one assignment
        self._contact_buffer = np.zeros((4, nw, 3))
        self.contact_offset, self.contact_offset_rate, self.contact_drift, self.contact_position = (
            self._contact_buffer
        )
        self.contact_jacobian = np.zeros((nw, 3, nv))
        # the Jacobians the contact forces act through in the equation of motion: J_C itself,
        # unless a pivoting tyre's scrub moment rides on the normal force (set_pivot_scrub)
        self.force_jacobian = self.contact_jacobian
        self._scrub_jacobian = np.zeros((nw, 3, nv))
        # moment Jacobians of a line contact (wheel-body angular Jacobian projected on the wheel's
        # heading ĥ = ŷ × n / |ŷ × n| and on the ground normal n): moment_jacobian[i] (2, nv),
        # rows (roll about ĥ, yaw about n)
        self.moment_jacobian = np.zeros((nw, 2, nv))
        self.wheel_radius = robot.wheel_radius
        self._base_frame_id = robot.base_frame_id
        self._lower = np.tril_indices(nv, -1)
        # the base frame on the free-flyer root joint, same axes: its LWA angular Jacobian is
        # [0, R, 0] (ω_world = R ω_base) and its angular drift is zero, exactly as Pinocchio's
        # (getFrameJacobian, getFrameClassicalAcceleration) — no calls needed for them
        frame = self.model.frames[self._base_frame_id]
        root = self.model.joints[frame.parentJoint]
        self._base_on_root = (
            frame.parentJoint == 1
            and root.shortname() == "JointModelFreeFlyer"
            and root.idx_v == 0
            and np.array_equal(frame.placement.rotation, np.eye(3))
        )
        self._symmetrize = True
        probe = pin.neutral(self.model)
        pin.computeAllTerms(self.model, self.data, probe, np.ones(nv))
        self._symmetrize = not np.array_equal(self.data.M, self.data.M.T)
        if not self._symmetrize:
            # M, h and J_com are what computeAllTerms writes: views of pin.Data (eigenpy shares
            # the memory, which each pass overwrites in place) instead of copies made every tick
            self.M, self.h, self.com_jacobian = self.data.M, self.data.nle, self.data.Jcom
        from rollwalk.wbc import configuration_kernels  # numba code, compiled or loaded here

        self._contact_terms = configuration_kernels.contact_terms
        self._configuration_terms = configuration_kernels.configuration_terms
        self._pin_views = self._views_of_data()
        self._update_contacts(False)  # compile (or load from the cache) now, not in the first tick
        if self._pin_views is not None:  # and the configuration terms (their kernel), at rest
            self.update(probe, np.zeros(nv))
        # and the rows the constraints build from these arrays
        configuration_kernels.warm_up(self.M, self.h, self.contact_jacobian, self.moment_jacobian)
        configuration_kernels.warm_up_motion_task_rows(self)  # the controller's task rows
        configuration_kernels.warm_up_hard_rows(self)  # and its level-0 rows

    def _views_of_data(self) -> tuple | None:
        """The arrays of ``pin.Data`` that :func:`configuration_kernels.configuration_terms`
        reads (eigenpy views of its memory, which each pass overwrites in place), or None where
        that kernel does not apply: not two wheels, a wheel frame away from its joint's origin
        or axes, the base frame not on a free-flyer root, views that do not follow the data, or
        a kernel whose floats differ from the frame calls' at a test state (then :meth:`update`
        runs its Pinocchio frame calls)."""
        model, data = self.model, self.data
        frames = [model.frames[f] for f in self.wheel_frame_ids]
        at_joint = all(np.array_equal(f.placement.homogeneous, np.eye(4)) for f in frames)
        if self.num_wheels != 2 or not self._base_on_root or not at_joint or self._symmetrize:
            return None
        support = np.zeros((2, self.nv), dtype=np.bool_)
        for row, frame in enumerate(frames):
            for j in model.supports[frame.parentJoint][1:]:
                joint = model.joints[j]
                support[row, joint.idx_v : joint.idx_v + joint.nv] = True

        def fresh() -> tuple:
            (jl, left), (jr, right) = ((f.parentJoint, data.oMi[f.parentJoint]) for f in frames)
            return (
                data.J, left.rotation, left.translation, data.v[jl].vector, data.a[jl].vector,
                right.rotation, right.translation, data.v[jr].vector, data.a[jr].vector, support,
                data.oMi[1].rotation, data.com[0], data.vcom[0], data.acom[0],
            )  # fmt: skip

        views = fresh()
        # they must follow the data: after a pass at another configuration, each still equals
        # what pin.Data gives (a copy would hold the values of before)
        other = pin.integrate(model, pin.neutral(model), np.linspace(0.1, 0.5, self.nv))
        pin.computeAllTerms(model, data, other, np.ones(self.nv))
        pin.centerOfMass(model, data, pin.ACCELERATION, False)
        if not all(np.array_equal(a, b) for a, b in zip(views, fresh(), strict=True)):
            return None
        # and the kernel must give Pinocchio's frame calls' floats (rollwalk.rotations.
        # rotated_as_pinocchio assumes this build's summation order): compare at that state
        self._pin_views = views
        self.update(other, np.linspace(-2.0, 2.0, self.nv))
        compiled = [np.array(getattr(self, name)) for name in _FRAME_TERMS]
        self._pin_views = None
        self.update(other, np.linspace(-2.0, 2.0, self.nv))
        if not all(np.array_equal(a, getattr(self, n)) for a, n in zip(compiled, _FRAME_TERMS, strict=True)):
            return None
        return views

    @classmethod
    def from_state(cls, robot: RobotModel, q: np.ndarray, v: np.ndarray) -> Configuration:
        """A new configuration already updated at ``(q, v)`` (convenient in tests)."""
        config = cls(robot)
        config.update(q, v)
        return config

    def update(self, q: np.ndarray, v: np.ndarray, moments: bool = True) -> None:
        """Recompute every quantity at ``(q, v)``: one kinematics/dynamics pass, no allocation
        of task matrices. ``moments=False`` leaves ``moment_jacobian`` stale (a point-contact
        tick, whose problem has no moment columns, does not read it)."""
        model, data = self.model, self.data
        self.q[:] = q
        self.v[:] = v
        # M, h, joint Jacobians, com, vcom, Jcom, and data.a = drift accelerations (q̈ = 0).
        pin.computeAllTerms(model, data, self.q, self.v)
        if self._symmetrize:  # Pinocchio versions that fill only the upper triangle: own copies
            np.copyto(self.M, data.M)
            self.M[self._lower] = self.M.T[self._lower]
            np.copyto(self.h, data.nle)
            np.copyto(self.com_jacobian, data.Jcom)
        pin.updateFramePlacements(model, data)
        # CoM drift J̇_com q̇: the CoM acceleration from data.a, which computeAllTerms left at the
        # drift accelerations (q̈ = 0); the same values as a forward pass with q̈ = 0, without it
        pin.centerOfMass(model, data, pin.ACCELERATION, False)
        views = self._pin_views
        if views is not None:  # the copies out of pin.Data and the contact terms: one compiled call
            try:
                self._configuration_terms(
                    *views, self._wheel_pose, self.wheel_jacobian, self._com_buffer, self.base_rotation,
                    self.base_angular_jacobian, self.wheel_drift, self.v, self.ground_normal,
                    self.wheel_radius, moments, self._wheel_twist, self._contact_buffer,
                    self.contact_jacobian, self.moment_jacobian,
                )  # fmt: skip
            except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
                reraise_interrupt(error)
            np.matmul(self.base_rotation, self.v[3:6], out=self.base_angular_velocity)
            self.wheel_joint_velocity[:] = self.v[self.wheel_idx_v]
            return
        com = self._com_buffer
        com[0] = data.com[0]
        com[1] = data.vcom[0]
        com[2] = data.acom[0]

        oMf = data.oMf
        base = self._base_frame_id
        rotation = self.base_rotation
        rotation[:] = oMf[base].rotation
        if self._base_on_root:  # [0, R, 0] and zero drift (set at construction): no Pinocchio calls
            self.base_angular_jacobian[:, 3:6] = rotation
            np.matmul(rotation, self.v[3:6], out=self.base_angular_velocity)
        else:
            np.copyto(self.base_angular_jacobian, pin.getFrameJacobian(model, data, base, _LWA)[3:6])
            self.base_angular_drift[:] = pin.getFrameClassicalAcceleration(model, data, base, _LWA).angular
            np.matmul(self.base_angular_jacobian, self.v, out=self.base_angular_velocity)

        pose, jac, drift = self._wheel_pose, self.wheel_jacobian, self.wheel_drift
        for i, frame in self._wheel_frames:
            pose[i] = oMf[frame].homogeneous
            jac[i] = _frame_jacobian(model, data, frame, _LWA)
            drift[i] = _frame_acceleration(model, data, frame, _LWA).vector
        self._update_contacts(moments)
        self.wheel_joint_velocity[:] = self.v[self.wheel_idx_v]

    def _update_contacts(self, moments: bool = True) -> None:
        """Contact geometry of both wheels and their rolling-constraint terms.

        ``r̂ = u/|u|`` with ``u = ŷ × (ŷ × n) = ŷ (ŷ·n) − n``; ``ŷ̇ = ω × ŷ`` gives
        ``ṙ = r (I − r̂ r̂ᵀ) u̇ / |u|``. The velocity of the wheel-body point at C is
        ``v_C = J_C q̇`` (eq. 16–17). Its time derivative *along the geometric contact point*
        (which stays at the bottom of the wheel, it does not spin with it) is
        ``J_C q̈ + a_W,drift + α_drift × r_WC + ω × ṙ_WC``; ``contact_drift`` is the last three
        terms. This is the exact acceleration-level rolling constraint; see
        ``constraints.NonholonomicConstraint`` for the paper's eq. (20) and how they differ.
        """
        # one compiled call (rollwalk.wbc.configuration_kernels) for the wheel twists J v and all
        # of the above, both wheels: as Python floats and NumPy calls it cost ~8 µs a tick
        try:
            self._contact_terms(
                self._wheel_pose,
                self.wheel_jacobian,
                self.wheel_drift,
                self.v,
                self.ground_normal,
                self.wheel_radius,
                moments,
                self._wheel_twist,
                self._contact_buffer,
                self.contact_jacobian,
                self.moment_jacobian,
            )
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            reraise_interrupt(error)

    def set_pivot_scrub(self, arms: np.ndarray | None) -> None:
        """The ground's scrub moment on pivoting tyres, ``μ_n,i = −arms[i] · f_z,i`` about the
        ground normal (world z) [N m] for wheel ``i``, in the equation of motion: the normal
        force then acts through ``J_C,z − arms[i] J_ω,z`` (``force_jacobian``). ``arms`` (N,)
        [m], signed; None or all zero: ``force_jacobian`` is ``contact_jacobian``. Call after
        :meth:`update`."""
        if arms is None or not any(np.asarray(arms, dtype=float).tolist()):  # np.any's truth, ~2 µs less
            self.force_jacobian = self.contact_jacobian
            return
        out = self._scrub_jacobian
        np.copyto(out, self.contact_jacobian)
        for i, arm in enumerate(arms):
            if arm != 0.0:
                out[i, 2] -= arm * self.wheel_jacobian[i, 5]
        self.force_jacobian = out

    def add_external_generalized_force(self, tau_ext: np.ndarray, rows: slice) -> None:
        """Put an estimated external generalized force ``tau_ext`` (nv,) [N, N m] into the
        equation of motion (13), ``M q̈ + h = Sᵀ τ + J_Cᵀ λ + J_μᵀ μ + τ_ext``, on ``rows`` (the
        free-flyer's six: :mod:`rollwalk.wbc.momentum_observer`): ``h[rows] −= τ_ext[rows]``, which
        the floating-base rows (15a) and the torque map (15b) read. Call after :meth:`update`
        (which recomputes ``h``)."""
        self.h[rows] -= tau_ext[rows]

    @property
    def contact_point_velocity(self) -> np.ndarray:
        """(N, 3) [m/s] velocity of the wheel-body material point at C (zero when rolling)."""
        return self.contact_jacobian @ self.v
