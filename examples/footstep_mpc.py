"""The lateral footstep MPC (eq. 9–12) stepping an under-actuated LIPM, no robot, no simulator.

Each step, the first optimal foothold y_p,1 is applied (MPC); the CoM follows eq. (7) exactly.
Run: ``python examples/footstep_mpc.py``.
"""

import numpy as np

from rollwalk.models import LIPM
from rollwalk.planning import FootstepQP

Ts, v_ref = 0.35, 0.2  # step duration [s], lateral velocity command [m/s]
lipm = LIPM(com_height=0.54)
qp = FootstepQP(
    com_height=0.54,
    step_duration=Ts,
    horizon=3,
    clearance=0.22,
    d_min=0.12,
    d_max=0.40,
    weight_velocity=1.0,
    weight_step=1.0,
)
support_y, side = 0.11, +1  # start in left support, half-way through the step, at the apex of the
# periodic in-place gait (at rest, the CoM between the wheels would fall away: ×cosh(ω T_s))
y = np.array([support_y - support_y / np.cosh(lipm.omega * Ts / 2), 0.0])  # [y_c, ẏ_c]
T0 = Ts / 2
for step in range(12):
    footholds = qp.solve(y, support_y, T0, side, v_ref)
    A, B = lipm.transition(T0)
    T0 = Ts
    y = A @ y + B * support_y  # eq. (9): the CoM at touchdown
    print(
        f"step {step:2d}  support {'L' if side > 0 else 'R'} at {support_y:+.3f} m   next foothold "
        f"{footholds[0]:+.3f} m   ẏ_c at touchdown {y[1]:+.3f} m/s"
    )
    support_y, side = footholds[0], -side
