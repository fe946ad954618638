"""Footstep QP (eq. 9-12) against an independent solver, bounds, closed loop with the LIPM."""

import itertools

import numpy as np
import pytest
import scipy.linalg

from rollwalk.errors import InfeasibleProblemError
from rollwalk.models import LIPM
from rollwalk.planning import FootstepQP

ZC, TS, D = 0.54, 0.3, 0.22


def make_qp(periodic=True, N=3, Q=1.0, R=1.0, d_min=0.12, d_max=0.40, clearance=D):
    return FootstepQP(
        com_height=ZC,
        step_duration=TS,
        horizon=N,
        clearance=clearance,
        d_min=d_min,
        d_max=d_max,
        weight_velocity=Q,
        weight_step=R,
        periodic_targets=periodic,
    )


def reference_solution(qp, y0, yp0, T0, s, v, v_targets, step_targets):
    """Eq. (12) by simulating the LIPM with expm (not eq. 8) and SLSQP on y_p directly."""
    w2 = 9.81 / ZC
    F = np.array([[0.0, 1.0, 0.0], [w2, 0.0, -w2], [0.0, 0.0, 0.0]])
    E0, Es = scipy.linalg.expm(F * T0), scipy.linalg.expm(F * TS)
    N = qp.horizon

    def velocities(yp):
        y = (E0 @ np.r_[y0, yp0])[:2]
        out = []
        for i in range(N):
            y = (Es @ np.r_[y, yp[i]])[:2]
            out.append(y[1])
        return np.array(out)

    def cost(yp):
        steps = np.diff(np.r_[yp0, yp])
        return qp.weight_velocity * np.sum((velocities(yp) - v_targets) ** 2) + qp.weight_step * np.sum(
            (steps - step_targets) ** 2
        )

    # velocities and steps are affine in y_p: extract them column by column, then solve the QP
    # by enumerating active sets (KKT conditions), independent of the condensing and of DAQP
    v0 = velocities(np.zeros(N))
    J = np.column_stack([velocities(np.eye(N)[i]) - v0 for i in range(N)])
    Dm = np.eye(N) - np.eye(N, k=-1)
    c = step_targets + np.r_[yp0, np.zeros(N - 1)]
    H = qp.weight_velocity * J.T @ J + qp.weight_step * Dm.T @ Dm
    g = qp.weight_velocity * J.T @ (v0 - v_targets) - qp.weight_step * Dm.T @ c
    sign = s * np.array([(-1.0) ** i for i in range(1, N + 1)])
    G = sign[:, None] * Dm  # G y_p - sign * [yp0, 0..] in [d_min, d_max]
    off = sign * np.r_[yp0, np.zeros(N - 1)]
    best = None
    for active in itertools.product((0, -1, 1), repeat=N):
        rows = [i for i in range(N) if active[i]]
        b = np.array([(qp.d_min if active[i] < 0 else qp.d_max) + off[i] for i in rows])
        Ga = G[rows]
        K = np.block([[H, Ga.T], [Ga, np.zeros((len(rows), len(rows)))]])
        sol = np.linalg.solve(K, np.r_[-g, b])
        yp, lam = sol[:N], sol[N:]
        val = G @ yp - off
        if np.any(val < qp.d_min - 1e-9) or np.any(val > qp.d_max + 1e-9):
            continue
        # multipliers: upper bound active -> lam >= 0, lower bound active -> lam <= 0
        if any(lam[k] * active[i] < -1e-9 for k, i in enumerate(rows)):
            continue
        best = yp
        break
    assert best is not None
    return best, cost


@pytest.mark.parametrize("periodic", [False, True])
def test_matches_independent_solver_on_random_instances(periodic):
    rng = np.random.default_rng(1 if periodic else 2)
    for N in (3, 5):
        qp = make_qp(periodic, N=N, Q=rng.uniform(0.5, 5.0), R=rng.uniform(0.5, 5.0))
        for _ in range(15):
            s = int(rng.choice([1, -1]))
            yp0 = rng.uniform(-0.3, 0.3)
            y0 = np.array([yp0 - s * rng.uniform(-0.05, 0.15), rng.uniform(-0.8, 0.8)])
            T0, v = rng.uniform(0.0, TS), rng.uniform(-0.3, 0.3)
            sign = s * np.array([(-1.0) ** i for i in range(1, N + 1)])
            if periodic:  # targets of the periodic gait (checked on their own below)
                v_t, step_t = qp.targets(s, v)
                np.testing.assert_allclose(step_t, sign * D + v * TS)
            else:
                v_t, step_t = np.full(N, v), sign * D
            ours = qp.solve(y0, yp0, T0, s, v)
            ref, cost = reference_solution(qp, y0, yp0, T0, s, v, v_t, step_t)
            assert ours.shape == (N,)
            assert cost(ours) <= cost(ref) + 1e-7 * max(1.0, cost(ref))
            np.testing.assert_allclose(ours, ref, atol=2e-4)
            np.testing.assert_allclose(
                qp.predicted_velocities(y0, yp0, T0, ours)[-1],
                LIPM(ZC).propagate(*_touchdown(y0, yp0, T0, ours), ours[-1], TS)[1],
                atol=1e-9,
            )


def _touchdown(y0, yp0, T0, footholds):
    lipm = LIPM(ZC)
    y, yd, _ = lipm.propagate(y0[0], y0[1], yp0, T0)
    for f in footholds[:-1]:
        y, yd, _ = lipm.propagate(y, yd, f, TS)
    return y, yd


def test_periodic_targets_are_a_periodic_gait():
    qp = make_qp()
    lipm = LIPM(ZC)
    for v in (0.0, 0.2, -0.3):
        # left support now (s = +1): step 1 right foot, step 2 left foot, ...
        v_t, step_t = qp.targets(1, v)
        assert step_t[0] == pytest.approx(-D + v * TS)
        # the touchdown velocities of the periodic gait repeat when simulated with those steps
        vel_in = qp.periodic_touchdown_velocity(D, v)  # end of stance on the right foot
        vel_out = qp.periodic_touchdown_velocity(-D, v)  # end of stance on the left foot
        assert v_t[0] == pytest.approx(vel_in) and v_t[1] == pytest.approx(vel_out)
        # find the touchdown state on the right foot at 0 by shooting and check periodicity
        A, B = lipm.transition(TS)
        step_in, step_out = -D + v * TS, D + v * TS
        y = np.linalg.solve(A @ A - np.eye(2), np.array([step_in + step_out, 0.0]) - B * step_out)
        y1 = A @ y + B * 0.0
        assert y1[1] == pytest.approx(vel_in)
        # from that periodic touchdown state (right support on the foothold at 0, a whole step
        # to go), the MPC chooses the periodic gait's steps itself: left at step_out, then back
        footholds = qp.solve(y, 0.0, TS, -1, v)
        np.testing.assert_allclose(footholds[0], step_out, atol=1e-6)
        np.testing.assert_allclose(footholds[1], step_out + step_in, atol=1e-6)
    # in-place walking: (d/2) ω tanh(ω Ts / 2), CoM moving left at the end of right stance
    w = lipm.omega
    assert qp.periodic_touchdown_velocity(D, 0.0) == pytest.approx(D / 2 * w * np.tanh(w * TS / 2))


def test_sign_convention_left_support_steps_right():
    qp = make_qp()
    support_y = 0.11
    y_p = qp.solve(np.array([0.06, 0.0]), support_y, TS, 1, 0.0)
    assert y_p[0] < support_y - qp.d_min  # step 1 (right foot) lands right of the left foot
    assert y_p[1] > y_p[0] + qp.d_min  # step 2 (left foot) left of it
    y_p = qp.solve(np.array([-0.06, 0.0]), -0.11, TS, -1, 0.0)
    assert y_p[0] > -0.11 + qp.d_min


@pytest.mark.parametrize("yd", [-4.0, -1.5, 1.5, 4.0])
@pytest.mark.parametrize("s", [1, -1])
def test_bounds_hold_exactly_under_large_disturbances(yd, s):
    qp = make_qp(N=4)
    y_p = qp.solve(np.array([0.0, yd]), 0.11 * s, 0.1, s, 0.0)
    steps = np.diff(np.r_[0.11 * s, y_p])
    signed = s * np.array([(-1.0) ** i for i in range(1, 5)]) * steps
    assert np.all(signed >= qp.d_min - 1e-9) and np.all(signed <= qp.d_max + 1e-9)
    assert np.any(np.isclose(signed, qp.d_max, atol=1e-9) | np.isclose(signed, qp.d_min, atol=1e-9))


@pytest.mark.parametrize("v_ref", [0.0, 0.1, -0.15])
def test_closed_loop_converges_to_commanded_velocity(v_ref):
    """MPC: re-solve each step, apply the first foothold, simulate the LIPM."""
    qp = make_qp()
    lipm = LIPM(ZC)
    s, yp = 1, 0.11
    y = np.array([0.11 - 0.11 / np.cosh(lipm.omega * TS), 0.0])  # after the DS weight shift
    steps, positions = [], []
    for _ in range(30):
        # replan 3 times within the step (remaining time shrinking), like the planner does
        for T0 in (TS, 2 * TS / 3, TS / 3):
            y_mid = lipm.propagate(y[0], y[1], yp, TS - T0)
            footholds = qp.solve(np.array(y_mid[:2]), yp, T0, s, v_ref)
        y = np.array(lipm.propagate(y[0], y[1], yp, TS)[:2])
        steps.append(footholds[0] - yp)
        positions.append(y[0])
        yp, s = footholds[0], -s
    mean_velocity = (positions[-1] - positions[-11]) / (10 * TS)
    assert mean_velocity == pytest.approx(v_ref, abs=5e-3)
    last = np.array(steps[-10:])
    assert np.all(np.sign(last[:-1]) == -np.sign(last[1:]))  # alternating
    np.testing.assert_allclose(np.abs(last - v_ref * TS), D, atol=0.02)


def test_bad_input_raises():
    qp = make_qp()
    with pytest.raises(ValueError):
        qp.solve(np.array([np.nan, 0.0]), 0.11, 0.2, 1, 0.0)
    with pytest.raises(ValueError):
        qp.solve(np.array([0.0, 0.0]), 0.11, 0.2, 0, 0.0)
    with pytest.raises(ValueError):
        qp.solve(np.array([0.0, 0.0]), 0.11, -0.1, 1, 0.0)
    with pytest.raises(ValueError):
        qp.solve(np.array([0.0, 0.0]), 0.11, 0.2, 1, np.inf)
    with pytest.raises(ValueError):
        make_qp(d_min=0.5, d_max=0.2)
    assert issubclass(InfeasibleProblemError, RuntimeError)
