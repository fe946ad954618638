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
        _, r = _simulate(robot, dt, 0.15, np.zeros(6))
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


def test_unknown_applied_forces_restart_the_estimate(robot):
    """A tick whose applied forces are unknown (the QP fell back) restarts the observer from 0;
    an observe at the same time again holds it."""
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
    np.testing.assert_array_equal(observer.observe(0.299, q, v, M), held)  # no time passed
    observer.applied(None)
    assert not observer.observe(0.3, q, 2.0 * np.ones(model.nv), M).any()
    observer.applied(np.zeros(model.nv))
    assert observer.observe(0.301, q, 2.0 * np.ones(model.nv), M)[:BASE_ROWS].any()
    with pytest.raises(ValueError):
        MomentumObserver(model, 0.0)


def test_an_absurd_state_resets_the_observer_instead_of_poisoning_it(robot):
    """A finite state whose momentum overflows (the WBC's fuzzer sends 1e300): the estimate
    stays finite (0) and the next sane ticks observe again, as at a start."""
    model = robot.pin_model
    observer = MomentumObserver(model, 50.0)
    q = robot.nominal_configuration()
    M = pin.crba(model, model.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    observer.observe(0.0, q, np.zeros(model.nv), M)
    observer.applied(np.zeros(model.nv))
    with np.errstate(over="ignore", invalid="ignore"):
        r = observer.observe(0.001, q, np.full(model.nv, 1e300), M)
    assert np.all(np.isfinite(r)) and not r.any()
    observer.applied(np.zeros(model.nv))
    for k in range(2, 5):
        r = observer.observe(k * 1e-3, q, np.zeros(model.nv), M)
        observer.applied(np.zeros(model.nv))
        assert np.all(np.isfinite(r))
    assert r[:BASE_ROWS].any()  # observing again (gravity unopposed)


def test_the_world_wrench_rotates_the_base_rows(robot):
    observer = MomentumObserver(robot.pin_model, 10.0)
    observer.estimate[:6] = [1.0, 0.0, 0.0, 0.0, 2.0, 0.0]
    yaw = pin.rpy.rpyToMatrix(0.0, 0.0, np.pi / 2)
    np.testing.assert_allclose(observer.wrench_world(yaw), [0.0, 1.0, 0.0, -2.0, 0.0, 0.0], atol=1e-15)


def _pushed_stand(mode: str):
    from rollwalk.config import apply_overrides
    from rollwalk.loop import ClosedLoop
    from rollwalk.scenarios import get_scenario

    scenario = get_scenario("stand")
    config = scenario.defaults()
    apply_overrides(
        config,
        [
            "duration_s=0.75",
            "push.time_s=0.5",
            "push.delta_v=1.0,0,0",
            f"wbc.external_wrench_observer={mode}",
        ],
    )
    loop = ClosedLoop(config)
    try:
        return loop.run()
    finally:
        loop.close()


def test_a_push_is_observed_and_the_wbc_holds_the_pelvis_against_it():
    """MuJoCo, standing, the estimated state: a forward push of 26 kg × 1.0 m/s over 0.1 s at
    the pelvis. The logged estimate (world x) follows the push force through the observer's lag,
    the other components stay small, and with it in the level-0 dynamics the pelvis pitches far
    less than without it (where it yields about the hip axes: docs/robustness.md). Measured:
    the estimate 0.97 of the push force over its second half; peak pitch 0.26 rad with it,
    0.80 rad (a fall, at 0.60 s) without."""
    observed = _pushed_stand("on")
    t = observed["time"].ravel()
    push = observed["external_force"]
    wrench = observed["external_wrench_est"]
    during = (t >= 0.55) & (t < 0.6)  # the push's second half: the estimate has caught up (1/K_O = 20 ms)
    before = (t > 0.2) & (t < 0.5)
    force = push[during, 0].mean()
    assert force > 200.0 and np.all(push[before] == 0.0)
    assert np.abs(wrench[during, 0] - push[during, 0]).mean() < 0.15 * force
    assert np.abs(wrench[during, 1:3]).max() < 0.15 * force
    assert np.linalg.norm(wrench[before, :3], axis=1).max() < 15.0  # the estimate's everyday noise
    blind = _pushed_stand("off")
    assert np.isnan(blind["external_wrench_est"]).all()  # off: not computed

    def peak_pitch(log) -> float:  # [rad] of the true base (the quaternion xyzw: derived later)
        x, y, z, w = log["q_true"][:, 3:7].T
        return float(np.abs(np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))).max())

    assert peak_pitch(observed) < 0.5 * peak_pitch(blind)
