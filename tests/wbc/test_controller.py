"""WholeBodyController on single ticks: physics of the solution, phases, fallback, options."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from wbc_helpers import random_state

from rollwalk.constants import GRAVITY
from rollwalk.references import ContactPhase, LocomotionMode, TaskReferences
from rollwalk.robot.model import RobotModel
from rollwalk.robot.state import state_from_qv
from rollwalk.wbc import WBCConfig, WholeBodyController
from rollwalk.wbc.stack import force_slice

ROBOT = RobotModel.default()
G = GRAVITY


def _standing(rng=None, speed=0.0):
    q = ROBOT.nominal_configuration()
    v = np.zeros(ROBOT.nv) if rng is None else speed * rng.normal(size=ROBOT.nv)
    state = state_from_qv(ROBOT, 0.0, q, v)
    refs = TaskReferences(
        com_position_world=state.com_position_world.copy(),
        base_rotation_world=_rotation(state.q),
        wheel_centre_position_world=state.wheel_centre_position_world.copy(),
    )
    return state, refs


def _rotation(q):
    import pinocchio as pin

    return pin.Quaternion(q[3:7]).toRotationMatrix()


def _check_equation_of_motion(wbc: WholeBodyController, tau: np.ndarray) -> None:
    """M q̈ + h = Sᵀ τ + Σ (J_Cᵀ λ + J_μᵀ μ) on all nv rows (DAQP's hierarchical mode softens level 0
    too, with rho_soft: its residuals scale with the lower levels' costs, ~1e-5 relative)."""
    rtol = 1e-9 if wbc.config.solver == "cascade" else 1e-4
    c = wbc.configuration
    sol = wbc.last_solution
    generalized = np.zeros(ROBOT.nv)
    generalized[ROBOT.actuated_idx_v] = tau
    for i in range(2):
        generalized += c.contact_jacobian[i].T @ sol.forces_world[i]
        generalized += c.moment_jacobian[i].T @ sol.moments[i]
    np.testing.assert_allclose(c.M @ sol.qdd + c.h, generalized, rtol=rtol, atol=1e-6)


@pytest.mark.parametrize("solver", ["cascade", "daqp_hierarchical"])
def test_static_stand_carries_the_weight(solver):
    state, refs = _standing()
    wbc = WholeBodyController(ROBOT, WBCConfig(solver=solver))
    tau = wbc.compute(state, refs)
    sol = wbc.last_solution
    assert sol.success and wbc.qp_failures == 0
    assert np.all(np.abs(tau) <= ROBOT.effort_limit)
    assert sol.torque_ratio <= 1.0 + 1e-6  # the QP itself (before the safety clip) kept eq. (15b)
    assert sol.forces_world[:, 2].sum() == pytest.approx(ROBOT.total_mass * G, rel=1e-5)
    np.testing.assert_allclose(sol.forces_world[0], sol.forces_world[1], atol=1e-6)  # symmetric
    assert sol.nonholonomic_residual < 1e-8
    assert np.abs(sol.qdd).max() < 0.1  # near rest (the nominal CoM is over the axles to ~1e-4 m)
    _check_equation_of_motion(wbc, tau)
    expected_timers = {"configuration", "assembly", "level_0", "total"}
    if solver == "cascade":
        expected_timers |= {"level_1", "level_2"}
    assert expected_timers <= set(wbc.last_timing_us)


def test_both_solvers_agree_on_a_moving_state():
    rng = np.random.default_rng(0)
    state, refs = _standing(rng, speed=0.3)
    refs.com_position_world[0] += 0.02
    taus = []
    for solver in ("cascade", "daqp_hierarchical"):
        wbc = WholeBodyController(ROBOT, WBCConfig(solver=solver))
        taus.append(wbc.compute(state, refs))
        _check_equation_of_motion(wbc, taus[-1])
    np.testing.assert_allclose(taus[0], taus[1], atol=1e-3 * np.abs(taus[0]).max())


def test_single_support_swing_wheel_has_no_force_and_tracks():
    state, refs = _standing()
    refs.phase = ContactPhase.LS
    refs.mode = LocomotionMode.HYBRID
    refs.wheel_centre_acceleration_world[1] = [0.0, 0.0, 2.0]  # lift the right wheel
    # weights that favour the swing wheel (the double-support ones): it is tracked
    ds = WBCConfig()
    swing_first = WBCConfig(single_support_levels=dict(ds.levels), single_support_weights=dict(ds.weights))
    wbc = WholeBodyController(ROBOT, swing_first)
    tau = wbc.compute(state, refs)
    sol = wbc.last_solution
    assert sol.success
    np.testing.assert_allclose(sol.forces_world[1], 0.0, atol=1e-9)
    assert sol.forces_world[0, 2] == pytest.approx(ROBOT.total_mass * G, rel=0.05)
    c = wbc.configuration
    a_swing = c.wheel_jacobian[1, :3] @ sol.qdd + c.wheel_drift[1, :3]
    # level 1 shares it with the CoM, base, stance-wheel and (light) posture tasks
    np.testing.assert_allclose(a_swing, [0.0, 0.0, 2.0], atol=1e-2)
    _check_equation_of_motion(wbc, tau)
    com_error_swing_first = _com_acceleration_error(wbc, refs)
    # the default single-support weights put the CoM first (WBCConfig docstring)
    wbc = WholeBodyController(ROBOT, WBCConfig())
    tau = wbc.compute(state, refs)
    assert wbc.last_solution.success
    np.testing.assert_allclose(wbc.last_solution.forces_world[1], 0.0, atol=1e-9)
    _check_equation_of_motion(wbc, tau)
    assert _com_acceleration_error(wbc, refs) < 0.5 * com_error_swing_first


def _com_acceleration_error(wbc, refs) -> float:
    """‖c̈ − c̈_des‖ [m/s²] of the last solution (c̈_des of the CoM task, eq. 21)."""
    c, sol = wbc.configuration, wbc.last_solution
    achieved = c.com_jacobian @ sol.qdd + c.com_drift
    return float(np.linalg.norm(achieved - wbc.task("com").desired_acceleration(c, refs)))


def _hard_lock_config() -> WBCConfig:
    """The wheel lock and point-foot rows as hard constraints (left out of the task levels).
    Without the joint-limit rows: in this random standing state the hard lock, the point feet
    and the ankle rolls' bounds (±50 rad/s² at rest with a 0.1 s horizon) leave no solution
    within the torque limits (`hard_infeasibility` says so), which is why the lock is soft by
    default."""
    config = WBCConfig(joint_limits=False)
    for levels in (config.levels, config.single_support_levels):
        del levels["wheel_lock"], levels["point_foot"]
    return config


def test_wheels_locked_hold_their_spin():
    rng = np.random.default_rng(1)
    state, refs = _standing(rng, speed=0.1)
    refs.wheels_locked = True
    idx = ROBOT.actuated_idx_v[list(ROBOT.wheel_joint_indices)]
    hard = _hard_lock_config()
    wbc = WholeBodyController(ROBOT, hard)
    wbc.compute(state, refs)
    demand = -hard.wheel_lock_gain * state.v[idx]  # the angle is latched on this first tick
    np.testing.assert_allclose(wbc.last_solution.qdd[idx], demand, atol=1e-8)
    # by default the lock is a level-1 task of weight 10: nearly met, never infeasible
    soft = WholeBodyController(ROBOT, WBCConfig())
    soft.compute(state, refs)
    assert not soft.last_solution.fallback
    np.testing.assert_allclose(soft.last_solution.qdd[idx], demand, rtol=0.15)


def test_wheel_lock_returns_to_the_latched_angle():
    """After walking begins the lock pulls a wheel back to the angle it had then:
    q̈_W = −k q̇_W − k_p (q_W − q_W,hold), the angle error wrapped to (−π, π]."""
    state, refs = _standing()
    refs.wheels_locked = True
    config = _hard_lock_config()
    wbc = WholeBodyController(ROBOT, config)
    wbc.compute(state, refs)  # latches the wheel angles
    model = ROBOT.pin_model
    j = model.joints[model.getJointId(ROBOT.wheel_joint_names[0])]
    angle = np.arctan2(state.q[j.idx_q + 1], state.q[j.idx_q]) + 0.1  # rolled 0.1 rad since
    state.q[j.idx_q], state.q[j.idx_q + 1] = np.cos(angle), np.sin(angle)
    wbc.compute(state, refs)
    assert wbc.last_solution.qdd[j.idx_v] == pytest.approx(-config.wheel_lock_position_gain * 0.1, rel=1e-6)


def test_paper_nonholonomic_form_runs():
    state, refs = _standing()
    wbc = WholeBodyController(ROBOT, WBCConfig(nonholonomic_form="paper"))
    tau = wbc.compute(state, refs)
    assert wbc.last_solution.success and np.all(np.isfinite(tau))


def test_torque_limits_hold_when_tight():
    rng = np.random.default_rng(2)
    q, v = random_state(ROBOT, rng, speed=0.5)
    state = state_from_qv(ROBOT, 0.0, ROBOT.nominal_configuration(), v)
    _, refs = _standing()
    refs.com_acceleration_world[:] = [3.0, 0.0, 0.0]
    # at 20 % of the limits this tick needs ≈ 63 % of them; at 10 % the unconstrained optimum
    # would exceed them, so eq. (15b) binds inside the QP
    wbc = WholeBodyController(ROBOT, WBCConfig(torque_limit_fraction=0.1))
    tau = wbc.compute(state, refs)
    assert np.all(np.abs(tau) <= 0.1 * ROBOT.effort_limit + 1e-9)
    # the limits bind (so this can fail) and the QP's own torques respect them, not only the clip
    assert wbc.last_solution.success and 0.99 <= wbc.last_solution.torque_ratio <= 1.0 + 1e-6


def test_failure_falls_back_to_decayed_torques_and_is_counted(caplog):
    state, refs = _standing()
    config = WBCConfig(fallback_decay=0.5)
    wbc = WholeBodyController(ROBOT, config)
    tau_ok = wbc.compute(state, refs).copy()
    bad = state_from_qv(ROBOT, 0.001, state.q, state.v)
    bad.v[7] = np.nan
    with caplog.at_level(logging.WARNING, logger="rollwalk.wbc.controller"):
        tau = wbc.compute(bad, refs)
    assert wbc.qp_failures == 1
    assert wbc.last_solution.fallback and not wbc.last_solution.success
    np.testing.assert_allclose(tau, 0.5 * tau_ok)
    assert "fallback" in caplog.text
    # infeasible hard constraints (f_min above f_max) also fall back
    broken = WholeBodyController(ROBOT, WBCConfig(min_normal_force=3000.0, max_normal_force=2000.0))
    tau = broken.compute(state, refs)
    assert broken.qp_failures == 1 and np.all(np.isfinite(tau))
    np.testing.assert_allclose(tau, 0.0)  # no previous torques: decays from zero


def test_config_validation():
    with pytest.raises(ValueError, match="unknown WBC tasks"):
        WBCConfig(levels={"bogus": 1})
    with pytest.raises(ValueError, match="level 0"):
        WBCConfig(levels={"com": 0})
    with pytest.raises(ValueError, match="solver"):
        WBCConfig(solver="osqp")
    with pytest.raises(ValueError, match="nonholonomic_form"):
        WBCConfig(nonholonomic_form="approximate")
    with pytest.raises(ValueError, match="fallback_decay"):
        WBCConfig(fallback_decay=2.0)


def test_custom_levels_change_the_hierarchy():
    """CoM alone at level 1, everything else at level 2: the CoM acceleration is exact."""
    state, refs = _standing()
    refs.com_acceleration_world[:] = [0.5, 0.2, 0.3]
    levels = {name: 2 for name in WBCConfig().levels}
    levels["com"] = 1
    wbc = WholeBodyController(ROBOT, WBCConfig(levels=levels))
    wbc.compute(state, refs)
    c, sol = wbc.configuration, wbc.last_solution
    np.testing.assert_allclose(c.com_jacobian @ sol.qdd + c.com_drift, [0.5, 0.2, 0.3], atol=1e-6)
    assert force_slice(ROBOT.nv, 1) == slice(21, 24)


def test_rolling_velocity_gain_feeds_back_slip():
    """With k > 0 the rolling rows ask the slipping contact point to decelerate: b = −drift − k v_C."""
    q = ROBOT.nominal_configuration()
    v = np.zeros(ROBOT.nv)
    v[ROBOT.actuated_idx_v[list(ROBOT.wheel_joint_indices)]] = 5.0  # spinning in place: slip
    state = state_from_qv(ROBOT, 0.0, q, v)
    _, refs = _standing()
    wbc = WholeBodyController(ROBOT, WBCConfig(rolling_velocity_gain=20.0))
    wbc.compute(state, refs)
    c = wbc.configuration
    slip = c.contact_point_velocity[0]
    assert abs(slip[0]) > 0.1
    a_contact = c.contact_jacobian[0] @ wbc.last_solution.qdd + c.contact_drift[0]
    np.testing.assert_allclose(a_contact, -20.0 * slip, atol=1e-6)


def test_a_wrapped_ctrl_c_is_not_a_qp_failure():
    """A Ctrl-C that a library wraps in a ValueError propagates as KeyboardInterrupt instead of
    becoming a QP fallback (which would let the run go on as if nothing was pressed)."""
    state, refs = _standing()
    wbc = WholeBodyController(ROBOT, WBCConfig())

    def interrupted_solve(levels, n, timer=None, stacked=None):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as interrupt:
            raise ValueError("wrapped by a library") from interrupt

    wbc.solver.solve = interrupted_solve
    with pytest.raises(KeyboardInterrupt):
        wbc.compute(state, refs)
    assert wbc.qp_failures == 0
