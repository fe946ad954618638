"""Sagittal rolling: moving-reference LQR, constrained MPC, reference generator."""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from rollwalk.errors import InfeasibleProblemError
from rollwalk.models import CartLIPM
from rollwalk.planning import RollingLimits, RollingLQR, RollingMPC, SagittalReference
from rollwalk.planning.rolling import tracking_error

Q = np.diag([1.0, 1e4, 1.0, 1e3])
R = 10.0
LOOSE = RollingLimits(zmp_offset_max=10.0, wheel_acceleration_max=1e4, friction_coefficient=100.0)


@pytest.fixture(scope="module")
def model():
    return CartLIPM(0.54)


def test_lqr_law_is_eq6_with_moving_reference(model):
    lqr = RollingLQR(model, Q, R)
    x = np.array([0.3, 0.4, 0.35, 0.2])
    v = 1.2
    x_star = np.array([x[0], v, x[0], v])
    assert lqr.input(x, v) == pytest.approx(-lqr.K @ (x - x_star))
    np.testing.assert_allclose(tracking_error(x, v), x - x_star)
    # translation invariance: shifting CoM and wheel together changes nothing
    assert lqr.input(x + [5.0, 0, 5.0, 0], v) == pytest.approx(lqr.input(x, v))


def test_lqr_closed_loop_does_not_fight_position(model):
    """A position push changes nothing in steady state: the robot does not roll back."""
    lqr = RollingLQR(model, Q, R)
    x = np.array([0.0, 1.0, 0.0, 1.0])
    assert lqr.input(x, 1.0) == 0.0
    x = np.zeros(4)
    for _ in range(400):
        x = model.integrate(x, lqr.input(x, 0.8), 0.005)
    np.testing.assert_allclose([x[1], x[3], x[2] - x[0]], [0.8, 0.8, 0.0], atol=1e-4)


def sampled_data_lqr_gain(model, dt):
    """Discrete LQR of the continuous cost under zero-order hold, computed independently:
    stage cost by quadrature of expm, gain by doubling."""
    F = np.zeros((5, 5))
    F[:4, :4], F[:4, 4] = model.A, model.B
    W = scipy.linalg.block_diag(Q, R)
    Wd = scipy.integrate.quad_vec(lambda t: scipy.linalg.expm(F * t).T @ W @ scipy.linalg.expm(F * t), 0, dt)[
        0
    ]
    E = scipy.linalg.expm(F * dt)
    Ad, Bd = E[:4, :4], E[:4, 4:]
    Qd, Nd, Rd = Wd[:4, :4], Wd[:4, 4:], Wd[4:, 4:]
    # structure-preserving doubling (quadratic convergence) on the cross-term-free form
    Rinv = np.linalg.inv(Rd)
    Ak, Gk, Hk = Ad - Bd @ Rinv @ Nd.T, Bd @ Rinv @ Bd.T, Qd - Nd @ Rinv @ Nd.T
    for _ in range(60):
        Winv = np.linalg.inv(np.eye(4) + Gk @ Hk)
        Ak, Gk, Hk = Ak @ Winv @ Ak, Gk + Ak @ Winv @ Gk @ Ak.T, Hk + Ak.T @ Hk @ Winv @ Ak
    P = Hk
    K = np.linalg.solve(Rd + Bd.T @ P @ Bd, Bd.T @ P @ Ad + Nd.T)
    return K.ravel()


def test_unconstrained_mpc_matches_lqr(model):
    dt = 0.005
    mpc = RollingMPC(model, Q, R, LOOSE, dt=dt, horizon=100)
    lqr = RollingLQR(model, Q, R)
    K_d = sampled_data_lqr_gain(model, dt)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.normal(size=4) * [0.05, 0.5, 0.05, 0.5]
        v = rng.uniform(-2, 2)
        u_mpc = mpc.input(x, v)
        # exactly the sampled-data LQR (terminal cost = its cost-to-go) ...
        assert u_mpc == pytest.approx(-K_d @ tracking_error(x, v), rel=1e-5, abs=1e-6)
        # ... and close to the continuous LQR of eq. (5)-(6) (O(dt · closed-loop pole))
        assert u_mpc == pytest.approx(lqr.input(x, v), rel=0.08)
    # and the closed loops agree over a velocity step
    xa = xb = np.zeros(4)
    for _ in range(200):
        xa = model.integrate(xa, mpc.input(xa, 1.0), dt)
        xb = model.integrate(xb, lqr.input(xb, 1.0), dt)
    np.testing.assert_allclose(xa[[1, 3]], xb[[1, 3]], atol=0.02)


def test_mpc_respects_limits_when_active(model):
    limits = RollingLimits(zmp_offset_max=0.1, wheel_acceleration_max=8.0, friction_coefficient=0.8)
    mpc = RollingMPC(model, Q, R, limits, dt=0.02, horizon=40)
    lqr = RollingLQR(model, Q, R)
    assert abs(lqr.input(np.zeros(4), 3.0)) > 8.0  # the LQR would violate the input limit
    x = np.zeros(4)
    dt = 0.02
    max_u = max_off = 0.0
    for _ in range(150):
        plan = mpc.solve(x, 3.0)
        assert np.all(np.abs(plan.inputs) <= 8.0 + 1e-6)
        offsets = mpc.predicted_errors(x, 3.0, plan.inputs)
        assert np.all(np.abs(offsets[1:, 2] - offsets[1:, 0]) <= 0.1 + 1e-6)
        x = model.integrate(x, plan.first_input, dt)
        max_u = max(max_u, abs(plan.first_input))
        max_off = max(max_off, abs(x[2] - x[0]))
    assert max_u == pytest.approx(8.0, abs=1e-6)  # the limit was active
    assert max_off <= 0.1 + 1e-6
    assert x[1] == pytest.approx(3.0, abs=0.05)


def test_friction_bounds_the_offset(model):
    limits = RollingLimits(zmp_offset_max=1.0, friction_coefficient=0.2)
    assert limits.offset_bound(model) == pytest.approx(0.2 * 0.54)


def test_mpc_infeasible_state_raises_with_problem(model):
    mpc = RollingMPC(model, Q, R, RollingLimits(zmp_offset_max=0.1, wheel_acceleration_max=1.0))
    with pytest.raises(InfeasibleProblemError) as info:
        mpc.solve(np.array([0.0, 0.0, 0.3, 2.0]), 0.0)
    assert info.value.problem is not None


def test_mpc_discretization_is_exact(model):
    mpc = RollingMPC(model, Q, R, LOOSE, dt=0.03, horizon=5)
    np.testing.assert_allclose(mpc.Ad, scipy.linalg.expm(model.A * 0.03), rtol=1e-12)
    U = np.array([1.0, -2.0, 0.5, 0.0, 3.0])
    x0 = np.array([0.0, 0.2, 0.01, 0.1])
    e = mpc.predicted_errors(x0, 0.0, U)
    x = x0.copy()
    for k in range(5):
        x = model.integrate(x, U[k], 0.03)
    # e = x − [x_c0 + v* t, v*, x_c0 + v* t, v*] with v* = 0
    np.testing.assert_allclose(e[-1], x - [x0[0], 0, x0[0], 0], atol=1e-10)


def test_sagittal_reference_samples_exact_solution_and_reinitialises(model):
    lqr = RollingLQR(model, Q, R)
    ref = SagittalReference(model, lqr, reinit=True)
    ref.reset(0.0, (0.0, 0.0, 0.0, 0.0))
    u = ref.replan(0.0, 0.0, 0.0, 0.0, 1.0)
    s = ref.sample(0.01)
    x1 = model.integrate(np.zeros(4), u, 0.01)
    np.testing.assert_allclose(
        [s.com_position, s.com_velocity, s.zmp_position, s.zmp_velocity], x1, atol=1e-12
    )
    assert s.zmp_acceleration == u
    # re-init: CoM and wheel position from the estimate, wheel velocity from the reference
    ref.replan(0.01, 0.5, 0.2, 0.45, 1.0)
    s = ref.sample(0.01)
    assert (s.com_position, s.com_velocity, s.zmp_position) == pytest.approx((0.5, 0.2, 0.45))
    assert s.zmp_velocity == pytest.approx(x1[3])
    # open loop: the estimate is ignored
    ref2 = SagittalReference(model, lqr, reinit=False)
    ref2.reset(0.0, (0.0, 0.0, 0.0, 0.0))
    ref2.replan(0.0, 0.0, 0.0, 0.0, 1.0)
    ref2.replan(0.01, 0.5, 0.2, 0.45, 1.0)
    assert ref2.sample(0.01).com_position == pytest.approx(x1[0])


def test_mpc_with_fallback_uses_the_saturated_lqr_when_infeasible(model):
    from rollwalk.planning import MPCWithFallback

    limits = RollingLimits(zmp_offset_max=0.1, wheel_acceleration_max=1.0)
    lqr = RollingLQR(model, Q, R, input_limit=1.0)
    ctrl = MPCWithFallback(RollingMPC(model, Q, R, limits), lqr)
    bad = np.array([0.0, 0.0, 0.3, 2.0])
    assert ctrl.input(bad, 0.0) == lqr.input(bad, 0.0) and abs(lqr.input(bad, 0.0)) == 1.0
    assert ctrl.failures == 1
    ctrl.input(np.zeros(4), 0.1)
    assert ctrl.failures == 1
