"""Closed loop: the WBC balances the robot on its wheels for 10 s (ground-truth state).

References: Cart-LIPM LQR balance (``wbc_helpers.BalanceReferences``), CoM over the axles,
base upright, both wheels in contact, nominal posture. Checked every tick: torques finite and
within the URDF limits, no QP failure; at the end: no fall, CoM drift small; and the wheels roll
without slipping (contact-point velocity of the wheel body, from the simulator state).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from wbc_helpers import BalanceReferences

from rollwalk.robot.model import RobotModel
from rollwalk.robot.state import state_from_qv
from rollwalk.wbc import WBCConfig, WholeBodyController
from rollwalk.wbc.configuration import Configuration

DURATION_S = 10.0
DT = 0.001


def _backend(name: str, robot: RobotModel):
    if name == "mujoco":
        from rollwalk.sim.mujoco_backend import MujocoBackend

        return MujocoBackend(robot)
    # pybullet is a required dependency: a missing backend is a failure, not a skip
    from rollwalk.sim.pybullet_backend import PybulletBackend

    return PybulletBackend(robot)


@pytest.mark.slow
@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_stand_10s(sim):
    robot = RobotModel.default()
    backend = _backend(sim, robot)
    backend.reset(robot.nominal_configuration(), np.zeros(robot.nv))
    wbc = WholeBodyController(robot, WBCConfig())
    q, v = backend.ground_truth()
    state = state_from_qv(robot, 0.0, q, v)
    balance = BalanceReferences(state.com_position_world, state.wheel_centre_position_world)
    com_start = state.com_position_world.copy()
    kin = Configuration(robot)
    max_slip = 0.0
    max_sim_slip = 0.0
    max_tilt = 0.0
    min_height = np.inf
    for k in range(int(DURATION_S / DT)):
        q, v = backend.ground_truth()
        state = state_from_qv(robot, k * DT, q, v)
        kin.update(q, v)
        refs = balance.update(
            state.com_position_world, state.com_velocity_world, kin.wheel_position, kin.wheel_velocity
        )
        tau = wbc.compute(state, refs)
        assert np.all(np.isfinite(tau))
        assert np.all(np.abs(tau) <= robot.effort_limit + 1e-9)
        assert wbc.last_solution.torque_ratio <= 1.0 + 1e-6  # the QP's torques, before the clip
        backend.set_torques(tau)
        backend.step(1)
        if k > 100:  # after the initial contact settling
            max_slip = max(max_slip, float(np.abs(kin.contact_point_velocity[:, :2]).max()))
            if hasattr(backend, "wheel_contact_slip"):  # the simulator's own contact points
                sim_slip = backend.wheel_contact_slip()
                assert np.all(np.isfinite(sim_slip)), "a wheel left the ground"
                max_sim_slip = max(max_sim_slip, float(sim_slip.max()))
        tilt = np.arccos(np.clip(pin.Quaternion(q[3:7]).toRotationMatrix()[2, 2], -1, 1))
        max_tilt = max(max_tilt, tilt)
        min_height = min(min_height, q[2])
    backend.close()
    assert wbc.qp_failures == 0
    assert wbc.level_skips <= 0.01 * wbc.ticks
    assert max_tilt < 0.2, f"base tilted {max_tilt:.3f} rad"
    assert min_height > 0.8, f"base dropped to {min_height:.3f} m"
    drift = np.linalg.norm(state.com_position_world[:2] - com_start[:2])
    assert drift < 0.05, f"CoM drifted {drift:.3f} m"
    assert max_slip < 0.01, f"contact point slipped at {max_slip:.4f} m/s"
    assert max_sim_slip < 0.01, f"simulator contact slipped at {max_sim_slip:.4f} m/s"


@pytest.mark.slow
def test_push_recovery_mujoco():
    """A 100 N push at the pelvis for 0.2 s (20 N s): the robot rolls away, comes back, stays up."""
    robot = RobotModel.default()
    backend = _backend("mujoco", robot)
    backend.reset(robot.nominal_configuration(), np.zeros(robot.nv))
    wbc = WholeBodyController(robot, WBCConfig())
    q, v = backend.ground_truth()
    state = state_from_qv(robot, 0.0, q, v)
    balance = BalanceReferences(state.com_position_world, state.wheel_centre_position_world)
    kin = Configuration(robot)
    max_tilt = 0.0
    for k in range(int(4.0 / DT)):
        if k == 500:
            backend.apply_external_force("pelvis", np.array([100.0, 0.0, 0.0]), 0.2)
        q, v = backend.ground_truth()
        state = state_from_qv(robot, k * DT, q, v)
        kin.update(q, v)
        refs = balance.update(
            state.com_position_world, state.com_velocity_world, kin.wheel_position, kin.wheel_velocity
        )
        backend.set_torques(wbc.compute(state, refs))
        backend.step(1)
        R = pin.Quaternion(q[3:7]).toRotationMatrix()
        max_tilt = max(max_tilt, float(np.arccos(np.clip(R[2, 2], -1.0, 1.0))))
    backend.close()
    assert wbc.qp_failures == 0
    assert max_tilt < 0.8
    assert q[2] > 0.85
    assert abs(state.com_position_world[0] - balance.x_ref) < 0.1


@pytest.mark.slow
@pytest.mark.parametrize("form", ["exact", "paper"])
def test_rolling_at_1_5_m_s_mujoco(form):
    """Ramp to 1.5 m/s in 1 s, roll 3 s more (the balance LQR also tracks the moving position).

    The exact rolling constraint tracks the speed without slipping. The paper's eq. (20) as
    written (material-point acceleration, spin-only ω_W) demands a wheel-centre acceleration of
    q̇_W² r ≈ 4.4 m/s² downwards at 1.5 m/s, and the robot falls: why "exact" is the default.
    """
    robot = RobotModel.default()
    backend = _backend("mujoco", robot)
    backend.reset(robot.nominal_configuration(), np.zeros(robot.nv))
    wbc = WholeBodyController(robot, WBCConfig(nonholonomic_form=form))
    q, v = backend.ground_truth()
    state = state_from_qv(robot, 0.0, q, v)
    balance = BalanceReferences(state.com_position_world, state.wheel_centre_position_world)
    kin = Configuration(robot)
    max_slip = 0.0
    for k in range(int(4.0 / DT)):
        balance.advance(DT, 1.5 * min(1.0, k * DT))
        q, v = backend.ground_truth()
        state = state_from_qv(robot, k * DT, q, v)
        kin.update(q, v)
        refs = balance.update(
            state.com_position_world, state.com_velocity_world, kin.wheel_position, kin.wheel_velocity
        )
        backend.set_torques(wbc.compute(state, refs))
        backend.step(1)
        if k > 100 and q[2] > 0.5:
            max_slip = max(max_slip, float(np.abs(kin.contact_point_velocity[:, :2]).max()))
    backend.close()
    upright = q[2] > 0.85 and wbc.qp_failures == 0
    if form == "exact":
        assert upright
        assert state.com_velocity_world[0] == pytest.approx(1.5, abs=0.1)
        assert max_slip < 0.01
    else:
        assert not upright
