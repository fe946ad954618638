"""The generalized-momentum observer (rollwalk.wbc.momentum_observer) on Pinocchio's own forward
dynamics: the shipped robot floating free (no contacts), joint torques known, an external wrench
on the base that the observer is not told of."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rollwalk.robot.model import RobotModel
from rollwalk.wbc.momentum_observer import BASE_ROWS, MomentumObserver


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.default()


def _simulate(robot, dt, duration, wrench_base, gain=50.0, gravity=True, moving=True, onset=0.0):
    """Semi-implicit Euler on pin.aba (MuJoCo's and PyBullet's integrators step so) with the
    torques S^T τ(t) known to the observer and ``wrench_base`` (6,) [N, N m] — force and moment
    at the base origin, in the base frame — acting on the base body from ``onset`` [s] on,
    unknown to it. Returns the times and the observer's base-row estimates."""
    model = robot.pin_model.copy()
    if not gravity:
        model.gravity.setZero()
    data = model.createData()
    observer = MomentumObserver(model, gain)
    q = robot.nominal_configuration()
    v = np.zeros(model.nv)
    if moving:
        v = 0.5 * np.sin(np.arange(model.nv) + 1.0)  # every joint and the base moving
    actuated = robot.actuated_idx_v
    # a joint PD about a swaying posture (gains × each joint's own inertia), the wheels driven:
    # the motion of a robot, not a light ankle spun up to hundreds of rad/s
    inertia = 1.0 / np.diag(pin.computeMinverse(model, data, q))[actuated]  # effective, free-floating
    times, estimates = [], []
    for k in range(int(round(duration / dt))):
        t = k * dt
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        estimates.append(observer.observe(t, q, v, M)[:BASE_ROWS].copy())
        times.append(t)
        tau = np.zeros(model.nv)
        if moving:
            error = pin.difference(model, robot.nominal_configuration(), q)[actuated]
            sway = 0.2 * np.sin(7.0 * t + np.arange(actuated.size))
            tau[actuated] = inertia * (100.0 * (sway - error) - 20.0 * v[actuated])
        observer.applied(tau)
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        if t >= onset:
            fext[1] = pin.Force(wrench_base[:3], wrench_base[3:])  # the free-flyer body, its frame
        a = pin.aba(model, data, q, v, tau, fext)
        v = v + dt * a
        q = pin.integrate(model, q, dt * v)
    return np.array(times), np.array(estimates)


def test_the_coriolis_matrix_gives_the_mass_matrix_rate(robot):
    """The observer's premise, Ṁ = C + Cᵀ, for Pinocchio's C on the free-flyer (finite differences)."""
    model, data = robot.pin_model, robot.pin_model.createData()
    rng = np.random.default_rng(1)
    q = pin.integrate(model, robot.nominal_configuration(), 0.3 * rng.normal(size=model.nv))
    v = rng.normal(size=model.nv)
    C = pin.computeCoriolisMatrix(model, data, q, v).copy()

    def mass(qq):
        M = pin.crba(model, data, qq)
        return np.triu(M) + np.triu(M, 1).T

    eps = 1e-6
    M_dot = (mass(pin.integrate(model, q, eps * v)) - mass(pin.integrate(model, q, -eps * v))) / (2 * eps)
    np.testing.assert_allclose(M_dot, C + C.T, atol=1e-7 * np.abs(M_dot).max())


def test_at_rest_without_a_force_the_estimate_is_zero(robot):
    """No gravity, no motion, no torque: p stays 0 and so does r (to round-off)."""
    _, r = _simulate(robot, 1e-3, 0.1, np.zeros(6), gravity=False, moving=False)
    assert np.abs(r).max() < 1e-12


def test_without_a_force_the_estimate_is_the_discretisation_error(robot):
    """Moving under gravity and torques, no external force: r is the explicit-Euler error of the
    momentum balance, O(Δt) — small, and halved when Δt is."""
    worst = []
    for dt in (1e-3, 5e-4):
        _, r = _simulate(robot, dt, 0.3, np.zeros(6))
        worst.append(np.abs(r).max())
    assert worst[0] < 0.5  # [N, N m] on a 26 kg robot, weight 256 N
    assert 1.6 < worst[0] / worst[1] < 2.4


def test_a_constant_wrench_is_recovered_through_a_first_order_lag(robot):
    """A wrench constant in the base frame from t = 0.1 s: r follows τ_ext (1 − e^{−K_O (t − 0.1)})."""
    wrench = np.array([120.0, -40.0, 30.0, 5.0, -8.0, 2.0])  # [N] and [N m] at the base origin
    gain, onset = 50.0, 0.1
    t, r = _simulate(robot, 1e-3, 0.4, wrench, gain=gain, onset=onset)
    before = t < onset
    assert np.abs(r[before]).max() < 0.5
    late = t > onset + 8.0 / gain  # e^{-8}: converged
    np.testing.assert_allclose(r[late], np.broadcast_to(wrench, r[late].shape), atol=2.0)
    k = np.searchsorted(t, onset + 1.0 / gain)  # one time constant: 1 − 1/e of the step
    np.testing.assert_allclose(r[k], (1.0 - np.exp(-1.0)) * wrench, atol=0.03 * np.abs(wrench).max() + 2.0)


def test_unknown_applied_forces_hold_the_estimate(robot):
    """A tick whose applied forces are unknown (the QP fell back) re-anchors the integral: r held."""
    model = robot.pin_model
    observer = MomentumObserver(model, 50.0)
    q, v = robot.nominal_configuration(), np.zeros(model.nv)
    M = pin.crba(model, model.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(model, model.createData(), q)
    observer.observe(0.0, q, v, M)
    observer.applied(np.zeros(model.nv))  # gravity unopposed, the robot held still: r → g's base rows
    for k in range(1, 300):
        r = observer.observe(k * 1e-3, q, v, M)
        observer.applied(np.zeros(model.nv))
    np.testing.assert_allclose(r[:BASE_ROWS], g[:BASE_ROWS], rtol=1e-3)
    held = r.copy()
    observer.applied(None)
    np.testing.assert_array_equal(observer.observe(0.3, q, 2.0 * np.ones(model.nv), M), held)
    with pytest.raises(ValueError):
        MomentumObserver(model, 0.0)


def test_the_world_wrench_rotates_the_base_rows(robot):
    observer = MomentumObserver(robot.pin_model, 10.0)
    observer.estimate[:6] = [1.0, 0.0, 0.0, 0.0, 2.0, 0.0]
    yaw = pin.rpy.rpyToMatrix(0.0, 0.0, np.pi / 2)
    np.testing.assert_allclose(observer.wrench_world(yaw), [0.0, 1.0, 0.0, -2.0, 0.0, 0.0], atol=1e-15)
