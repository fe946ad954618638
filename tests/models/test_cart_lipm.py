"""Cart-LIPM (eq. 3-6): matrices, LQR against an independent ARE solution, exact discretization."""

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from rollwalk.models import CartLIPM

Q_PAPER = np.diag([1.0, 1e4, 1.0, 1e3])
R_PAPER = 10.0


def hamiltonian_are(A, B, Q, R):
    """Stabilizing ARE solution from the stable invariant subspace of the Hamiltonian."""
    n = A.shape[0]
    Bm = B.reshape(n, 1)
    H = np.block([[A, -Bm @ Bm.T / R], [-Q, -A.T]])
    w, V = np.linalg.eig(H)
    stable = V[:, w.real < 0]
    assert stable.shape[1] == n
    P = np.real(stable[n:] @ np.linalg.inv(stable[:n]))
    return 0.5 * (P + P.T)


def test_matrices_of_eq4():
    m = CartLIPM(0.54)
    w2 = 9.81 / 0.54
    assert m.omega == pytest.approx(np.sqrt(w2))
    x = np.array([0.3, -0.2, 0.1, 0.5])
    xdot = m.A @ x + m.B * 2.0
    np.testing.assert_allclose(xdot, [-0.2, w2 * (0.3 - 0.1), 0.5, 2.0])


@pytest.mark.parametrize("Q,R", [(Q_PAPER, R_PAPER), (np.diag([10.0, 1.0, 10.0, 1.0]), 0.1)])
def test_lqr_gain_matches_hamiltonian_solution(Q, R):
    m = CartLIPM(0.54)
    K = m.lqr_gain(Q, R)
    assert K.shape == (4,)
    P = hamiltonian_are(m.A, m.B, Q, R)
    np.testing.assert_allclose(K, m.B @ P / R, rtol=1e-6, atol=1e-8)
    assert np.all(np.linalg.eigvals(m.A - np.outer(m.B, K)).real < 0)


def test_lqr_accepts_diagonal_and_rejects_bad_weights():
    m = CartLIPM(0.54)
    np.testing.assert_allclose(m.lqr_gain(np.diag(Q_PAPER), R_PAPER), m.lqr_gain(Q_PAPER, R_PAPER))
    with pytest.raises(ValueError):
        m.lqr_gain(Q_PAPER, -1.0)
    with pytest.raises(ValueError):
        m.lqr_gain(np.eye(3), 1.0)
    with pytest.raises(ValueError):
        CartLIPM(-0.5)


def test_closed_loop_converges_to_commanded_velocity():
    """eq. (6) with the moving reference x* = [x_c, v*, x_c, v*], simulated with solve_ivp."""
    m = CartLIPM(0.54)
    K = m.lqr_gain(Q_PAPER, R_PAPER)
    v_ref = 1.0

    def f(_, x):
        e = np.array([0.0, x[1] - v_ref, x[2] - x[0], x[3] - v_ref])
        return m.A @ x + m.B * (-K @ e)

    sol = solve_ivp(f, (0.0, 3.0), np.zeros(4), rtol=1e-9, atol=1e-12, dense_output=True)
    x_end = sol.y[:, -1]
    assert x_end[1] == pytest.approx(v_ref, abs=1e-3)  # CoM velocity
    assert x_end[3] == pytest.approx(v_ref, abs=1e-3)  # wheel velocity
    assert x_end[2] - x_end[0] == pytest.approx(0.0, abs=1e-3)  # wheel under the CoM
    # the rise is fast with the paper's aggressive weights
    assert sol.sol(1.0)[1] > 0.9 * v_ref


def test_discretize_matches_expm_and_integration():
    m = CartLIPM(0.6)
    dt = 0.05
    Ad, Bd = m.discretize(dt)
    np.testing.assert_allclose(Ad, scipy.linalg.expm(m.A * dt), rtol=1e-12)
    x0 = np.array([0.1, 0.4, -0.05, 0.2])
    u = 3.0
    sol = solve_ivp(lambda _, x: m.A @ x + m.B * u, (0.0, dt), x0, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(Ad @ x0 + Bd * u, sol.y[:, -1], atol=1e-9)
    x1, acc = m.propagate(x0, u, dt)
    np.testing.assert_allclose(x1, sol.y[:, -1], atol=1e-9)
    assert acc == pytest.approx(m.omega**2 * (x1[0] - x1[2]))
