"""Benchmark: the motion planner's pieces (targets in rollwalk.bench).

* ``footstep_qp_us``: one :meth:`FootstepQP.solve` (N = 3; ``footstep_qp_n5_us`` for N = 5),
  target median ≤ 20 µs;
* ``lqr_step_us``: one velocity-tracking LQR input (eq. 6), target ≤ 5 µs;
* ``rolling_mpc_us``: one constrained Cart-LIPM MPC solve (N = 40, limits active during a 0 → 3 m/s
  step), target ≤ 100 µs;
* ``planner_tick_us``: one :meth:`MotionPlanner.update` that re-plans, over a roll → hybrid → roll
  run with an ideal tracker (target ≤ 50 µs); per-mode breakdowns and the cost of the ticks that
  only sample the plan (``planner_sample_us``) are reported alongside.
"""

from __future__ import annotations

import time

import numpy as np

from rollwalk.benchmarks import script_main, stats_s
from rollwalk.models import CartLIPM
from rollwalk.planning import (
    ContactPhase,
    FootstepQP,
    GaitEvent,
    GaitStateMachine,
    MotionPlanner,
    PlannerConfig,
    RollingLimits,
    RollingLQR,
    RollingMPC,
)
from rollwalk.robot.state import RobotState

Q = np.diag([1.0, 1e4, 1.0, 1e3])
R = 10.0
clock = time.perf_counter
_stats = stats_s


def bench_footstep(n_solves: int, horizon: int) -> dict:
    qp = FootstepQP(
        com_height=0.54,
        step_duration=0.3,
        horizon=horizon,
        clearance=0.22,
        d_min=0.12,
        d_max=0.4,
        weight_velocity=1.0,
        weight_step=1.0,
    )
    rng = np.random.default_rng(0)
    times = np.empty(n_solves)
    for k in range(n_solves):
        s = 1 if (k // 30) % 2 == 0 else -1  # support switches every 30 re-plans (a step)
        yp0 = 0.11 * s
        com = np.array([yp0 - s * rng.uniform(0.0, 0.1), rng.normal(0.0, 0.4)])
        T0 = 0.3 * (1.0 - (k % 30) / 30)
        t0 = clock()
        qp.solve(com, yp0, T0, s, 0.1)
        times[k] = clock() - t0
    return _stats(times)


def bench_lqr(n: int) -> dict:
    model = CartLIPM(0.54)
    lqr = RollingLQR(model, Q, R)
    rng = np.random.default_rng(1)
    states = rng.normal(size=(n, 4)) * [0.05, 0.5, 0.05, 0.5]
    times = np.empty(n)
    for k in range(n):
        x = states[k]
        t0 = clock()
        lqr.input(x, 1.0)
        times[k] = clock() - t0
    return _stats(times)


def bench_mpc(n: int) -> dict:
    model = CartLIPM(0.54)
    mpc = RollingMPC(model, Q, R, RollingLimits(), dt=0.02, horizon=40)
    times = []
    x = np.zeros(4)
    dt = 0.01
    for k in range(n):
        v = (0.0, 3.0, 1.0, -1.0)[(k // 300) % 4]  # velocity steps: limits become active
        t0 = clock()
        u = mpc.solve(x, v).first_input
        times.append(clock() - t0)
        x = model.integrate(x, u, dt)
    return _stats(times)


R_WHEEL = 0.08  # [m] wheel radius of the shipped robot


class IdealRobot:
    """A fake robot whose CoM and wheel centres follow the references' accelerations exactly
    (planner benchmarks and tests without a simulator); a wheel is in contact when its centre is
    within 1 mm of the wheel radius."""

    def __init__(self, com=(0.0, 0.0, 0.54)) -> None:
        self.t = 0.0
        self.com = np.array(com, dtype=float)
        self.vcom = np.zeros(3)
        self.wheels = np.array([[0.0, 0.11, R_WHEEL], [0.0, -0.11, R_WHEEL]])

    def state(self) -> RobotState:
        contact = self.wheels[:, 2] < R_WHEEL + 1e-3
        return RobotState(
            self.t,
            np.zeros(21),
            np.zeros(18),
            self.com.copy(),
            self.vcom.copy(),
            self.vcom.copy(),
            np.zeros(3),
            self.wheels.copy(),
            contact,
        )

    def track(self, refs, dt: float) -> None:
        """Advance ``dt`` [s] at the references' accelerations."""
        self.com = (
            refs.com_position_world + refs.com_velocity_world * dt + 0.5 * refs.com_acceleration_world * dt**2
        )
        self.vcom = refs.com_velocity_world + refs.com_acceleration_world * dt
        self.wheels = (
            refs.wheel_centre_position_world
            + refs.wheel_centre_velocity_world * dt
            + 0.5 * refs.wheel_centre_acceleration_world * dt**2
        )
        self.t += dt


def bench_planner(
    duration: float, use_mpc: bool, planner_dt: float = 0.01, control_dt: float = 0.001
) -> dict:
    cfg = PlannerConfig(use_mpc=use_mpc, planner_dt=planner_dt)
    planner = MotionPlanner(cfg)
    gait = GaitStateMachine(cfg.step_duration, cfg.weight_shift_duration)
    robot = IdealRobot()
    replan = {"roll": [], "hybrid_ds": [], "hybrid_ss": []}
    sample = []
    n = int(round(duration / control_dt))
    t_hybrid, t_roll = 0.3 * duration, 0.8 * duration
    events = [(t_hybrid, GaitEvent.HYBRID), (t_roll, GaitEvent.ROLL)]
    for _ in range(n):
        while events and robot.t >= events[0][0]:
            gait.process_event(events.pop(0)[1], robot.t)
        status = gait.update(robot.t)
        state = robot.state()
        due = robot.t >= planner._next_plan_s - 1e-9
        t0 = clock()
        refs = planner.update(state, (2.0, 0.0), status)
        dt_s = clock() - t0
        if due:
            key = (
                "roll"
                if status.mode.value == "roll"
                else ("hybrid_ds" if status.phase is ContactPhase.DS else "hybrid_ss")
            )
            replan[key].append(dt_s)
        else:
            sample.append(dt_s)
        robot.track(refs, control_dt)
    all_replans = [t for v in replan.values() for t in v]
    out = {"replan": _stats(all_replans), "sample": _stats(sample)}
    out.update({k: _stats(v) for k, v in replan.items() if v})
    return out


def run(quick: bool = False) -> dict:
    """Median and p99 [µs] of each planner piece (see the module docstring)."""
    n = 2_000 if quick else 20_000
    duration = 4.0 if quick else 20.0
    for warm in (bench_footstep(200, 3), bench_lqr(200), bench_mpc(200)):  # noqa: B007 (warm-up)
        pass
    lqr_planner = bench_planner(duration, use_mpc=False)
    mpc_planner = bench_planner(duration, use_mpc=True)
    return {
        "footstep_qp_us": bench_footstep(n, 3),
        "footstep_qp_n5_us": bench_footstep(n, 5),
        "lqr_step_us": bench_lqr(n),
        "rolling_mpc_us": bench_mpc(n // 2),
        "planner_tick_us": lqr_planner["replan"],
        "planner_tick_roll_us": lqr_planner["roll"],
        "planner_tick_hybrid_ss_us": lqr_planner["hybrid_ss"],
        "planner_tick_mpc_us": mpc_planner["replan"],
        "planner_sample_us": lqr_planner["sample"],
    }


def main() -> None:
    script_main(run, __doc__.splitlines()[0])


if __name__ == "__main__":
    main()
