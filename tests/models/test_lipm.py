"""Under-actuated LIPM (eq. 2, 7-8)."""

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from rollwalk.models import LIPM


@pytest.mark.parametrize("t", [0.0, 0.1, 0.35, 1.0])
def test_transition_matches_expm_of_augmented_system(t):
    lipm = LIPM(0.54)
    w2 = lipm.omega**2
    F = np.array([[0.0, 1.0, 0.0], [w2, 0.0, -w2], [0.0, 0.0, 0.0]])  # [y, ẏ, y_p]
    E = scipy.linalg.expm(F * t)
    A, B = lipm.transition(t)
    assert A.shape == (2, 2) and B.shape == (2,)
    np.testing.assert_allclose(A, E[:2, :2], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(B, E[:2, 2], rtol=1e-12, atol=1e-12)


def test_transition_matches_integration_of_eq2():
    lipm = LIPM(0.5, gravity=9.8)
    y0, y_p, t = np.array([0.02, -0.3]), 0.11, 0.4
    w2 = lipm.omega**2
    sol = solve_ivp(lambda _, y: [y[1], w2 * (y[0] - y_p)], (0.0, t), y0, rtol=1e-11, atol=1e-13)
    A, B = lipm.transition(t)
    np.testing.assert_allclose(A @ y0 + B * y_p, sol.y[:, -1], atol=1e-9)
    pos, vel, acc = lipm.propagate(y0[0], y0[1], y_p, t)
    np.testing.assert_allclose([pos, vel], sol.y[:, -1], atol=1e-9)
    assert acc == pytest.approx(w2 * (pos - y_p))


def test_orbital_energy_is_conserved():
    lipm = LIPM(0.54)
    e0 = lipm.orbital_energy(0.05, 0.3, 0.11)
    pos, vel, _ = lipm.propagate(0.05, 0.3, 0.11, 0.27)
    assert lipm.orbital_energy(pos, vel, 0.11) == pytest.approx(e0, rel=1e-10)
