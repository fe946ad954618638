"""Cart-LIPM velocity tracking with the paper's LQR (eq. 3–6), no robot, no simulator.

Prints the closed-loop response of eq. (4) to a 1 m/s step: the wheel (ZMP) first moves
backwards so that the CoM can accelerate forwards. Run: ``python examples/cart_lipm_lqr.py``.
"""

import numpy as np

from rollwalk.models import CartLIPM
from rollwalk.planning import RollingLQR

model = CartLIPM(com_height=0.54)
lqr = RollingLQR(model, Q=np.diag([1.0, 1e4, 1.0, 1e3]), R=10.0, input_limit=20.0)  # paper weights
print("K =", np.round(model.lqr_gain(np.diag([1.0, 1e4, 1.0, 1e3]), 10.0), 2))

state = np.zeros(4)  # [x_c, ẋ_c, x_p, ẋ_p]
dt = 0.001  # [s]
for k in range(1501):
    u = lqr.input(state, velocity_ref=1.0)  # ẍ_p [m/s^2], eq. (6)
    if k % 100 == 0:
        offset = state[2] - state[0]
        print(
            f"t = {k * dt:4.1f} s   ẋ_c = {state[1]:5.2f} m/s   x_p − x_c = {offset:+.3f} m   u = {u:+6.2f}"
        )
    state = state + dt * (model.A @ state + model.B * u)  # eq. (4), explicit Euler
